"""The swarm path's pieces: compiled math equal to CPython's, per-robot draws, columns."""

import math

import numpy as np
import pytest
from numba import njit

from epuck_swarm.compiled import hypot, wrap
from epuck_swarm.contract import STOP, Action, Kind, drive_at, steer, wheels
from epuck_swarm.runspec import RunSpec
from epuck_swarm.seeding import UniformDraws, robot_streams
from epuck_swarm.swarm import Commands, RobotDraws
from epuck_swarm.trial import Trial


@njit
def _compiled_math(a, b, exponent, out):  # pragma: no cover
    for i in range(a.size):
        out[i, 0] = hypot(a[i], b[i])
        out[i, 1] = math.atan2(a[i], b[i])
        out[i, 2] = wrap(a[i])
        out[i, 3] = math.cos(a[i])
        out[i, 4] = math.sin(a[i])
        out[i, 5] = abs(a[i]) ** exponent[0]  # a constant exponent would be folded
        out[i, 6] = math.sqrt(abs(b[i]))


@pytest.mark.parametrize("scale", [1e-3, 1.0, 700.0, 1e-300, 1e150])
def test_compiled_math_is_cpythons_bit_for_bit(scale):
    rng = np.random.default_rng(7)
    a = rng.normal(size=20_000) * scale
    b = rng.normal(size=20_000) * scale
    b[:200] = 0.0
    a[200:400] = -0.0
    b[400:500] = a[400:500]
    out = np.empty((a.size, 7))
    _compiled_math(a, b, np.array([2.0]), out)
    ref = np.array(
        [
            [
                math.hypot(x, y),
                math.atan2(x, y),
                (x + math.pi) % (2 * math.pi) - math.pi,
                math.cos(x),
                math.sin(x),
                abs(x) ** 2.0,
                math.sqrt(abs(y)),
            ]
            for x, y in zip(a.tolist(), b.tolist(), strict=True)
        ]
    )
    same = (out == ref) | (np.isnan(out) & np.isnan(ref))
    assert same.all(), np.argwhere(~same)[:5]


def test_robot_draws_are_each_robots_uniform_draws_in_order():
    rngs, twins = robot_streams(3, 4), robot_streams(3, 4)
    draws = RobotDraws(rngs, width=8)
    singles = [UniformDraws(g, block=5) for g in twins]
    rng = np.random.default_rng(0)
    for _ in range(200):
        need = rng.integers(0, 12, size=4)  # sometimes wider than the buffer: it grows
        draws.ensure(need)
        for i in range(4):
            for _ in range(int(need[i])):
                got = draws.buffer[i, draws.pos[i]]
                draws.pos[i] += 1
                assert got == singles[i]()
        assert draws.take(1) == singles[1]()


def test_commands_round_trip_actions():
    acts = [
        STOP,
        steer(0.5),
        drive_at(-1.0, 2.5),
        Action(heading=None, grip=Kind.NP),
        Action(heading=None, release=True, broadcast=(1.0, 2.0)),
        wheels(1.5, -2.0),
        Action(heading=0.25, speed=0.0),
    ]
    cmd = Commands.of(acts, lambda b: list(b))
    back = [cmd.action(i) for i in range(len(acts))]
    assert back == acts
    assert cmd.asked_to_move().tolist() == [False, True, True, False, False, True, False]


@pytest.mark.parametrize(
    "algorithm, backend",
    [("naive", "grid"), ("threshold_learning", "grid"), ("desert_ant", "continuous")],
)
def test_swarm_path_is_taken_and_equals_the_per_robot_path(algorithm, backend):
    spec = RunSpec(
        algorithm=algorithm, backend=backend, size=16, density=0.3, steps=25, record_every=5,
        params={"faults": {"destroy_fraction": 0.2, "destroy_step": 10}},
    )  # fmt: skip
    runs = []
    for per_robot in (False, True):
        trial = Trial.build(spec, 5, per_robot=per_robot)
        assert (trial.program is None) == per_robot
        poses = []
        trial.start()
        while trial.t < spec.steps:
            trial.step()
            poses.append(trial.backend.poses())
        trial.finish()
        cols = trial.columns()
        runs.append((np.array(poses), cols.state_list(), cols.item_type.tolist(), trial.tau))
    (pa, sa, ia, ta), (pb, sb, ib, tb) = runs
    assert np.array_equal(pa, pb) and sa == sb and ia == ib and ta == tb
    assert "destroyed" in sa
