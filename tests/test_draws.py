"""A robot's random draws: taken in blocks, yet the generator's own sequence."""

import numpy as np

from epuck_swarm.navigation import RandomWalk
from epuck_swarm.seeding import UniformDraws
from epuck_swarm.testing import perceive


def test_block_draws_are_the_generators_own_sequence():
    # a robot's draws come in blocks of 64, yet are exactly its scalar draws, in order
    draw = UniformDraws(np.random.default_rng(11), block=64)
    twin = np.random.default_rng(11)
    got = [draw() for _ in range(150)]  # across two block boundaries
    assert got == [twin.random() for _ in range(150)]
    uniform = np.random.default_rng(12)
    walk = RandomWalk(10.0, UniformDraws(np.random.default_rng(12)))
    walk.bearing(perceive())
    assert walk.direction == uniform.uniform(0.0, 2 * np.pi)
    assert walk.remaining == uniform.uniform(0.0, 10.0) - 1.0
