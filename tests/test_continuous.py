"""The continuous backend against physics and analytic geometry."""

import math

import numpy as np
import pytest

from epuck_swarm.backends.continuous import ContinuousBackend
from epuck_swarm.config import engine_with
from epuck_swarm.contract import PROXIMITY_BEARINGS, Action, Kind
from epuck_swarm.runspec import RunSpec
from epuck_swarm.stress import overlap
from epuck_swarm.trial import Trial
from tests.helpers import engine, hand_world, place


def lone_robot(size=60, items=None, **physics):
    b = ContinuousBackend(hand_world(size, items), engine(**physics), 1, seed=3)
    return b


def test_straight_motion_at_commanded_speed():
    b = lone_robot()
    place(b, 0, 30.5, 20.5, math.pi / 2)  # facing north, 30 cells of free floor ahead
    for _ in range(2):  # accelerate
        b.sense()
        b.step([Action(heading=0.0, avoid=False)])
    y0 = b.poses()[0, 1]
    steps = 10
    for _ in range(steps):
        b.sense()
        b.step([Action(heading=0.0, avoid=False)])
    pose = b.poses()[0]
    speed = (pose[1] - y0) * b.cell / (steps * b.step_seconds)
    assert speed == pytest.approx(b.engine.physics.cruise_speed, rel=0.02)
    assert abs(pose[0] - 30.5) < 0.01  # straight


def test_turns_at_the_commanded_rate():
    b = lone_robot()
    place(b, 0, 30.5, 30.5, 0.0)
    b.sense()
    b.step([Action(heading=math.pi / 2, speed=0.0)])  # turn on the spot
    cfg = b.engine
    w_max = cfg.body.max_wheel_speed / (cfg.body.axle / 2)
    # A quarter turn needs pi/2 / w_max = 0.32 s of full-rate turning, under one 0.845 s step;
    # the first tick turns at the wheel limit, later ticks at gain x remaining error.
    assert b.poses()[0, 2] == pytest.approx(math.pi / 2, abs=0.05)  # P-controller tail
    assert np.hypot(*(b.poses()[0, :2] - (30.5, 30.5))) < 0.01  # on the spot
    tick = b.tick_seconds
    first = min(cfg.physics.turn_gain * math.pi / 2, w_max)
    b2 = lone_robot()
    place(b2, 0, 30.5, 30.5, 0.0)
    b2._moving[0] = True
    b2._goal[0] = math.pi / 2
    b2._avoid[0] = False
    b2._speed[0] = 0.0
    b2._tick(replan=True)  # Chipmunk moves bodies before it solves: the first substep is still
    th0 = b2.poses()[0, 2]
    b2._tick(replan=True)
    turned = b2.poses()[0, 2] - th0
    expected = min(first, cfg.physics.turn_gain * (math.pi / 2 - th0))
    assert turned / tick == pytest.approx(expected, rel=0.02)


def test_each_distance_sensor_against_the_walls():
    size = 12
    b = lone_robot(size)
    x, y, th = 3.3, 2.2, 0.4
    place(b, 0, x, y, th)
    p = b.sense()[0]
    r = b.radius
    rng_cells = b.engine.sensors.proximity_range
    for j, bearing in enumerate(PROXIMITY_BEARINGS):
        a = th + bearing
        dx, dy = math.cos(a), math.sin(a)
        ts = []
        if dx > 0:
            ts.append((size - x) / dx)
        if dx < 0:
            ts.append(-x / dx)
        if dy > 0:
            ts.append((size - y) / dy)
        if dy < 0:
            ts.append(-y / dy)
        s = min(ts) - r
        expected = max(0.0, 1.0 - s / rng_cells) if s <= rng_cells else 0.0
        assert p.proximity[j] == pytest.approx(expected, abs=1e-9), j
        assert p.proximity_kinds[j] == (Kind.WALL if expected > 0 else Kind.NOTHING)


def test_distance_sensor_sees_an_item_and_a_robot():
    size = 20
    b = ContinuousBackend(hand_world(size, {(12, 10): Kind.NP}), engine(), 2, seed=1)
    place(b, 0, 10.5, 10.5, -math.radians(10))  # sensor 0 points 10 deg south of east
    place(b, 1, 10.5, 13.0, 0.0)  # due north of robot 0
    p = b.sense()[0]
    half = b.half
    # Item square [12.25, 12.75] x [10.25, 10.75]: the ray at -10 deg is at y = 10.19 at
    # x = 12.25 and lower beyond, so it passes below the square.
    assert p.proximity_kinds[0] != Kind.NP
    # Sensor 2 points at 90 - 10 = 80 degrees; it passes the robot at (10.5, 13) at
    # perpendicular distance 2.5 sin(10 deg) = 0.43 < 0.5, so it hits that robot.
    a = -math.radians(10) + PROXIMITY_BEARINGS[2]
    assert abs(2.5 * math.cos(a)) < b.radius
    assert p.proximity_kinds[2] == Kind.ROBOT
    # Straight east (sensor 0 at heading 0): the east ray from y = 10.5 hits x = 12.25.
    place(b, 0, 10.5, 10.5, 0.0)
    place(b, 1, 3.0, 3.0, 0.0)
    p = b.sense()[0]
    s = (12.5 - half) - 10.5 - b.radius
    assert p.proximity[0] == pytest.approx(1 - s / 5.0, abs=1e-9)
    assert p.proximity_kinds[0] == Kind.NP
    # A robot straight along sensor 1 (45 deg) at centre distance 2.
    a1 = PROXIMITY_BEARINGS[1]
    place(b, 1, 10.5 + 2 * math.cos(a1), 10.5 + 2 * math.sin(a1), 0.0)
    p = b.sense()[0]
    assert p.proximity_kinds[1] == Kind.ROBOT
    assert p.proximity[1] == pytest.approx(1 - (2 - 2 * b.radius) / 5.0, abs=1e-9)


def test_camera_occlusion():
    items = {(7, 10): Kind.P, (9, 10): Kind.NP, (7, 13): Kind.NP}
    b = ContinuousBackend(hand_world(20, items), engine(), 1, seed=1)
    place(b, 0, 5.5, 10.5, 0.0)
    seen = {(d.kind, round(d.distance, 6)) for d in b.sense()[0].camera}
    assert (Kind.P, 2.0) in seen  # in line, nearest: visible
    assert (Kind.NP, 4.0) not in seen  # directly behind the P item: occluded
    assert (Kind.NP, round(math.hypot(2, 3), 6)) in seen  # off the line: visible
    cam = b.sense()[0].camera
    assert [d.distance for d in cam] == sorted(d.distance for d in cam)
    p_item = next(d for d in cam if d.kind == Kind.P)
    assert p_item.bearing == pytest.approx(0.0, abs=1e-9)


def test_camera_range_and_cone():
    items = {(11, 10): Kind.P, (4, 10): Kind.NP}
    b = ContinuousBackend(
        hand_world(20, items), engine_with({"sensors": {"camera_fov": 1.0}}), 1, seed=1
    )
    place(b, 0, 5.5, 10.5, 0.0)
    kinds = {d.kind for d in b.sense()[0].camera}
    assert Kind.NP not in kinds  # behind, outside the forward cone
    assert Kind.P not in kinds  # 6 cells ahead, beyond the 5-cell range


@pytest.mark.parametrize("dx,loadable", [(1.0, True), (1.05, True), (1.5, False), (-1.0, False)])
def test_gripper_reach(dx, loadable):
    b = ContinuousBackend(hand_world(20, {(10, 10): Kind.P}), engine(), 1, seed=1)
    place(b, 0, 10.5 - dx, 10.5, 0.0)
    p = b.sense()[0]
    assert (Kind.P in p.loadable) is loadable
    b.step([Action(heading=None, grip=Kind.P)])
    assert bool(b.carried()[0] == Kind.P) is loadable
    assert b.world_counts()[Kind.P] == (0 if loadable else 1)
    b.ledger.check(b.world_counts())


def test_delivery_counts_only_at_own_sink():
    w = hand_world(20, {(10, 10): Kind.P})
    b = ContinuousBackend(w, engine(), 1, seed=1)
    place(b, 0, 9.5, 10.5, 0.0)
    b.step([Action(heading=None, grip=Kind.P)])
    assert b.carried()[0] == Kind.P
    np_sink = w.sink(Kind.NP)
    place(b, 0, np_sink.centre[0] + 0.5, 1.5, -math.pi / 2)
    b.step([Action(heading=None, release=True)])
    assert b.carried()[0] == Kind.P and b.ledger.delivered[Kind.P] == 0
    p_sink = w.sink(Kind.P)
    place(b, 0, p_sink.centre[0] - 0.5, 1.5, -math.pi / 2)
    assert b.sense()[0].sink_p.at_sink
    b.step([Action(heading=None, release=True)])
    assert b.carried()[0] == 0 and b.ledger.delivered[Kind.P] == 1
    b.ledger.check(b.world_counts())


@pytest.mark.slow
def test_path_integration_error_under_one_percent():
    spec = RunSpec(size=40, density=0.02, swarm_density=0.1, steps=400)
    trial = Trial.build(spec, 5)
    b = trial.backend
    start = b.poses()[:, :2].copy()
    for _ in range(spec.steps):
        trial.step()
    true = b.poses()[:, :2] - start
    err = np.hypot(*(b.pi[:, :2] - true).T)
    assert (b.travelled > 20).all()
    assert (err / b.travelled < 0.01).all(), err / b.travelled


@pytest.mark.slow
def test_no_tunnelling_and_items_conserved_in_a_crowded_run():
    spec = RunSpec(size=16, density=0.4, swarm_density=1.0, steps=10_000 // 7 + 1)
    trial = Trial.build(spec, 11)
    b = trial.backend
    worst = 0.0
    for _ in range(spec.steps):
        trial.step()
        b.ledger.check(b.world_counts())
        worst = max(worst, overlap(b)[0])
        pose = b.poses()
        assert ((pose[:, :2] > 0) & (pose[:, :2] < spec.size)).all()
    assert b.ticks >= 10_000
    assert worst < 0.05, worst


@pytest.mark.slow
def test_naive_swarm_delivers_both_kinds():
    spec = RunSpec(size=24, density=0.2, ratio=0.5, swarm_density=0.5, steps=600)
    r = Trial.build(spec, 2).run()
    assert r.delivered_P > 0 and r.delivered_NP > 0
    assert 0 < r.E_P <= 1 and 0 < r.E_NP <= 1


def test_odometry_noise_makes_pi_drift():
    spec = RunSpec(
        size=30,
        density=0.02,
        swarm_density=0.1,
        steps=200,
        params={"physics": {"odometry_noise": 0.05}},
    )
    trial = Trial.build(spec, 5)
    start = trial.backend.poses()[:, :2].copy()
    for _ in range(spec.steps):
        trial.step()
    b = trial.backend
    err = np.hypot(*(b.pi[:, :2] - (b.poses()[:, :2] - start)).T)
    assert (err / b.travelled).mean() > 0.01
