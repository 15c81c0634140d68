"""The Levy forager's own unit tests, on hand-made perceptions (epuck_swarm.testing)."""

import math

import numpy as np
import pytest
from levy_forager import SPEC, LevyParams, LevyWalk

from epuck_swarm.contract import Kind
from epuck_swarm.errors import ConfigError
from epuck_swarm.seeding import UniformDraws
from epuck_swarm.testing import perceive, seen, swarm


def test_its_legs_follow_the_power_law():
    walk = LevyWalk(50.0, UniformDraws(np.random.default_rng(1)), mu=2.0, min_leg=1.0)
    legs = np.array([walk.leg_length() for _ in range(20_000)])
    assert legs.min() >= 1.0 and legs.max() <= 50.0
    # P(l > x) for p ~ l^-2 on [1, 50]: (1/x - 1/50) / (1 - 1/50)
    for x in (2.0, 5.0, 20.0):
        expected = (1 / x - 1 / 50) / (1 - 1 / 50)
        assert abs((legs > x).mean() - expected) < 0.01


def test_it_approaches_an_item_of_its_type():
    (robot,) = swarm(SPEC, 1, item_types=[Kind.P])
    robot.act(perceive(camera=[seen(Kind.P, bearing=0.4)]))
    action = robot.act(perceive(camera=[seen(Kind.P, bearing=0.4)]))
    assert robot.state == "approach" and math.isclose(action.heading, 0.4)


def test_its_legs_must_fit_their_bounds():
    with pytest.raises(ConfigError, match="levy.max_leg"):
        LevyParams(min_leg=5.0, max_leg=2.0)
    with pytest.raises(ConfigError, match="levy.mu"):
        LevyParams(mu=1.0)
