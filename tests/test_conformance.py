"""The conformance suite: the same hand-built scenes on both backends, and every controller.

As Gymnasium's env checker runs over every registered environment, the backend scenes run on
``grid`` and ``continuous`` alike, and the controller suite over ``registry.names()`` x both
backends. Where the backends must differ, ``epuck_swarm/contract.py`` says how ("Backends:")
and the test asserts exactly that. A scene is a 20 x 20 world with items where given and
robots put on cell centres with headings that are multiples of 45 degrees, so that the grid
can hold the same scene.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math

import numpy as np
import pytest

from epuck_swarm import registry
from epuck_swarm.backends.continuous import ContinuousBackend
from epuck_swarm.backends.grid import GridBackend
from epuck_swarm.config import Engine
from epuck_swarm.contract import PROXIMITY_BEARINGS, STOP, Action, Kind
from epuck_swarm.errors import ConfigError
from epuck_swarm.runspec import RunSpec
from epuck_swarm.stress import overlap
from epuck_swarm.trial import Trial
from epuck_swarm.world import World, nest_layout, sink_width
from tests.helpers import place

BACKENDS = ("grid", "continuous")
SIZE = 20
ENGINE = Engine()
SENSORS, PHYSICS = ENGINE.sensors, ENGINE.physics
#: The continuous body in cells: robot radius and item half side (contract.py's numbers).
RADIUS, HALF = 0.5, PHYSICS.item_size / 2
#: The P sink's first column: on the row above the sinks, in its delivery zone and not the
#: NP sink's (which starts sink_width columns to the east).
SINK_X = SIZE // 2 - sink_width(SIZE)


def hand_world(items: dict[tuple[int, int], Kind] | None = None) -> World:
    grid = np.zeros((SIZE, SIZE), dtype=np.int8)
    for (x, y), k in (items or {}).items():
        grid[x, y] = k
    sinks, start = nest_layout(SIZE)
    start = start[grid[start[:, 0], start[:, 1]] == 0]
    return World(items=grid, sinks=sinks, start_cells=start)


def scene(backend: str, robots, items=None, engine: Engine = ENGINE):
    """A backend with robots at ``[(x, y, q), ...]``: cell (x, y), heading q x 45 degrees."""
    world = hand_world(items)
    if backend == "grid":
        b = GridBackend(world, engine, len(robots), seed=0)
        b.place(np.array([(x, y) for x, y, _ in robots]), [q for _, _, q in robots])
        return b
    b = ContinuousBackend(world, engine, len(robots), seed=0)
    for i, (x, y, q) in enumerate(robots):
        place(b, i, x + 0.5, y + 0.5, math.remainder(q * math.pi / 4, 2 * math.pi))
    return b


def go(b, actions, steps: int = 1):
    """Sense and act ``steps`` times; the perceptions of the last sense before acting."""
    for _ in range(steps):
        perceptions = b.sense()
        b.step(list(actions))
    return perceptions


def lattice_count(b) -> int:
    return int(np.count_nonzero(b.lattice()))


# --------------------------------------------------------------------- gripper and sinks
@pytest.mark.parametrize("backend", BACKENDS)
def test_grip_in_reach_takes_the_item(backend):
    b = scene(backend, [(9, 10, 0)], {(10, 10): Kind.P})
    assert b.sense()[0].loadable == {Kind.P}
    b.step([Action(heading=None, grip=Kind.P)])
    assert b.carried()[0] == Kind.P and b.world_counts()[Kind.P] == 0
    assert lattice_count(b) == 0 and b.ledger.carried[Kind.P] == 1
    b.ledger.check(b.world_counts())
    assert b.sense()[0].carrying == Kind.P


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize(
    "item,grip",
    [
        ((11, 10), Kind.P),  # a free cell between: no reach
        ((10, 10), Kind.NP),
    ],
)  # in reach, the other kind
def test_a_failed_grip_takes_nothing(backend, item, grip):
    b = scene(backend, [(9, 10, 0)], {item: Kind.P})
    p = b.sense()[0]
    assert (Kind.P in p.loadable) is (item == (10, 10)) and Kind.NP not in p.loadable
    b.step([Action(heading=None, grip=grip)])
    assert b.carried()[0] == Kind.NOTHING and b.world_counts()[Kind.P] == 1
    b.ledger.check(b.world_counts())


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("where", ["behind", "diagonal"])
def test_the_gripper_reaches_round_on_the_grid_and_ahead_in_the_continuous_world(backend, where):
    """contract.py, Perception.loadable: any neighbour on the grid, the front one otherwise."""
    item = {"behind": (8, 10), "diagonal": (10, 11)}[where]
    b = scene(backend, [(9, 10, 0)], {item: Kind.NP})
    reaches = backend == "grid"
    assert (Kind.NP in b.sense()[0].loadable) is reaches
    b.step([Action(heading=None, grip=Kind.NP)])
    assert bool(b.carried()[0] == Kind.NP) is reaches
    b.ledger.check(b.world_counts())


def _carrying(backend: str, kind: Kind, y: int):
    """A robot in column SINK_X on row y that has gripped an item of ``kind``."""
    assert sink_width(SIZE) >= 2
    b = scene(backend, [(SINK_X, y, 0)], {(SINK_X + 1, y): kind})
    b.step([Action(heading=None, grip=kind)])
    assert b.carried()[0] == kind
    return b


@pytest.mark.parametrize("backend", BACKENDS)
def test_offload_at_its_own_sink_counts(backend):
    b = _carrying(backend, Kind.P, y=1)
    p = b.sense()[0]
    assert p.sink_p.at_sink and not p.sink_np.at_sink and p.beacon(Kind.P) is p.sink_p
    b.step([Action(heading=None, release=True)])
    assert b.carried()[0] == Kind.NOTHING and b.ledger.delivered[Kind.P] == 1
    b.ledger.check(b.world_counts())
    assert b.sense()[0].carrying == Kind.NOTHING


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize(
    "kind,y",
    [
        (Kind.NP, 1),  # at the P sink with an NP item
        (Kind.P, 2),
    ],
)  # two rows away from the P sink
def test_offload_elsewhere_is_refused(backend, kind, y):
    b = _carrying(backend, kind, y)
    p = b.sense()[0]
    assert p.sink_p.at_sink is (y == 1) and not p.sink_np.at_sink
    b.step([Action(heading=None, release=True)])
    assert b.carried()[0] == kind and sum(b.ledger.delivered.values()) == 0
    b.ledger.check(b.world_counts())


@pytest.mark.parametrize("backend", BACKENDS)
def test_beacons_point_at_the_sink_centres(backend):
    b = scene(backend, [(4, 12, 2)])  # heading north
    p = b.sense()[0]
    for kind, beacon in ((Kind.P, p.sink_p), (Kind.NP, p.sink_np)):
        cx, cy = b.world.sink(kind).centre
        dx, dy = cx - 4.5, cy - 12.5
        assert beacon.distance == pytest.approx(math.hypot(dx, dy), abs=1e-9)
        assert beacon.bearing == pytest.approx(math.atan2(dy, dx) - math.pi / 2, abs=1e-9)


# --------------------------------------------------------------------- communication
class Token:
    """A payload no backend knows (the contract carries any controller's message type)."""


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("payload", [Token(), 0], ids=["object", "falsy"])
def test_broadcast_heard_next_step_inside_the_radius_only(backend, payload):
    # receivers 3 cells and exactly comm_radius (5) north of the sender, and 7 cells
    b = scene(backend, [(10, 10, 0), (10, 13, 0), (10, 15, 2), (10, 17, 0)])
    assert SENSORS.comm_radius == 5.0
    before = b.sense()
    assert all(p.messages == () for p in before)
    b.step([Action(heading=None, broadcast=payload), STOP, STOP, STOP])
    ps = b.sense()
    assert ps[0].messages == () and ps[3].messages == ()  # not the sender, not at 7 cells
    (near,), (edge,) = ps[1].messages, ps[2].messages
    assert near.payload is payload and edge.payload is payload
    assert near.distance == pytest.approx(3.0, abs=1e-9)
    assert edge.distance == pytest.approx(5.0, abs=1e-9)
    assert near.bearing == pytest.approx(-math.pi / 2, abs=1e-9)  # south of an east-facer
    assert abs(edge.bearing) == pytest.approx(math.pi, abs=1e-9)  # behind a north-facer
    b.step([STOP] * 4)
    assert all(p.messages == () for p in b.sense())  # heard once


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_destroyed_robot_neither_hears_nor_sends(backend):
    b = scene(backend, [(10, 10, 0), (10, 12, 0), (10, 14, 0)])
    b.disable([1])
    b.sense()
    b.step([Action(heading=None, broadcast=Token()), Action(heading=None, broadcast=Token()), STOP])
    ps = b.sense()
    assert ps[1] is None
    (m,) = ps[2].messages  # only robot 0's: robot 1's broadcast was ignored
    assert m.distance == pytest.approx(4.0, abs=1e-9)


# --------------------------------------------------------------------- motion
@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize(
    "robot,items",
    [
        ((9, 10, 0), {(10, 10): Kind.NP}),  # an item ahead
        ((0, 10, 4), {}),
    ],
)  # the west wall ahead
def test_a_blocked_move_never_enters_the_obstacle(backend, robot, items):
    """contract.py, Action.heading: the grid refuses the move; the body stops at contact."""
    b = scene(backend, [robot], items)
    start = b.poses()[0].copy()
    go(b, [Action(heading=0.0, avoid=False)], steps=5)
    pose = b.poses()[0]
    assert lattice_count(b) == len(items)
    if backend == "grid":
        assert pose[:2].tolist() == start[:2].tolist()
        return
    assert overlap(b)[0] < 0.05
    assert abs(pose[1] - start[1]) < 1e-6  # straight at it: no sideways slip
    if items:  # the front of the body is at the item's near face
        assert pose[0] + RADIUS == pytest.approx(10.5 - HALF, abs=0.03)
    else:
        assert pose[0] - RADIUS == pytest.approx(0.0, abs=0.03)


@pytest.mark.parametrize("backend", BACKENDS)
def test_stop_stands_still(backend):
    """contract.py, Action.heading: STOP stands at once (grid) or from the next step."""
    b = scene(backend, [(5, 10, 0)])
    start = b.poses()[0].copy()
    go(b, [STOP], steps=3)
    assert np.abs(b.poses()[0] - start).max() < 1e-9  # from rest: no motion at all
    go(b, [Action(heading=0.0, avoid=False)], steps=3)
    cruising = b.poses()[0].copy()
    assert cruising[0] - start[0] > 2.0
    go(b, [STOP])
    braked = b.poses()[0].copy()
    coast = np.hypot(*(braked[:2] - cruising[:2]))
    assert coast == 0.0 if backend == "grid" else coast < 0.05
    go(b, [STOP], steps=2)
    assert np.abs(b.poses()[0] - braked).max() < 1e-9


@pytest.mark.parametrize("backend", BACKENDS)
def test_path_integration_after_a_known_path(backend):
    """contract.py, Perception.position: exact on the grid, within 1 % by odometry."""
    b = scene(backend, [(4, 6, 0)])
    start = b.poses()[0].copy()
    path = [0.0] * 5 + [math.pi / 2] + [0.0] * 3  # east five cells, turn left, north three
    travelled = 0.0
    last = start.copy()
    for bearing in path:
        go(b, [Action(heading=bearing, avoid=False)])
        now = b.poses()[0].copy()
        travelled += math.hypot(*(now[:2] - last[:2]))
        last = now
    p = b.sense()[0]
    true = last[:2] - start[:2]
    assert true[0] > 3.5 and true[1] > 2.0  # it went east, then north
    error = math.hypot(p.position[0] - true[0], p.position[1] - true[1])
    heading_error = abs(math.remainder(p.heading - last[2], 2 * math.pi))
    if backend == "grid":
        assert p.position == (5.0, 4.0) and tuple(true) == (5.0, 4.0)
        assert heading_error < 1e-12
    else:
        assert error < 0.01 * travelled and heading_error < 0.01


# --------------------------------------------------------------------- sensors
@pytest.mark.parametrize("backend", BACKENDS)
def test_camera_occlusion_and_range(backend):
    items = {(7, 10): Kind.P, (9, 10): Kind.NP, (7, 13): Kind.NP, (5, 16): Kind.P}
    b = scene(backend, [(5, 10, 0)], items)
    cam = b.sense()[0].camera
    seen = [(d.kind, round(d.distance, 6), round(d.bearing, 6)) for d in cam]
    assert seen == [
        (Kind.P, 2.0, 0.0),  # in line, nearest
        (Kind.NP, round(math.hypot(2, 3), 6), round(math.atan2(3, 2), 6)),
    ]
    # not seen: the NP item straight behind the P one, and the P item 6 cells north (range 5)


@pytest.mark.parametrize("backend", BACKENDS)
def test_camera_sees_robots_too(backend):
    b = scene(backend, [(5, 10, 0), (5, 12, 0)])
    (d,) = b.sense()[0].camera
    assert (d.kind, d.distance) == (Kind.ROBOT, pytest.approx(2.0, abs=1e-9))
    assert d.bearing == pytest.approx(math.pi / 2, abs=1e-9)


def _expected_reading(backend: str, cells: int, diagonal: bool) -> float:
    """Perception.proximity for an item ``cells`` steps away (contract.py's formulas)."""
    step = math.sqrt(2) if diagonal else 1.0
    if backend == "grid":
        gap = (cells - 1) * step
    else:  # ray from the centre to the square's near corner or face, less the body
        gap = (cells - HALF) * step - RADIUS
    return 1.0 - gap / SENSORS.proximity_range


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("heading", [0, 2, 5])
def test_proximity_bearings_follow_the_heading(backend, heading):
    """An item in each neighbour direction q is seen by sensor (q - heading) mod 8 alone."""
    offsets = [(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1)]
    assert PROXIMITY_BEARINGS == tuple(j * math.pi / 4 for j in range(8))
    for q, (dx, dy) in enumerate(offsets):
        for cells in (1, 3):
            b = scene(backend, [(10, 10, heading)], {(10 + cells * dx, 10 + cells * dy): Kind.P})
            p = b.sense()[0]
            j = (q - heading) % 8
            kinds = [Kind.P if i == j else Kind.NOTHING for i in range(8)]
            assert list(p.proximity_kinds) == kinds, (q, cells)
            expected = _expected_reading(backend, cells, diagonal=q % 2 == 1)
            assert p.proximity[j] == pytest.approx(expected, abs=1e-9), (q, cells)
            assert sum(p.proximity) == pytest.approx(p.proximity[j])


# --------------------------------------------------------------------- every controller
SMALL = dict(size=12, density=0.3, ratio=0.5, swarm_density=0.7, steps=40, record_every=20)


def check_acts(name: str, backend: str, steps: int = SMALL["steps"]) -> None:
    """act returns an Action; broadcasts, states and roles are the declared ones."""
    spec = registry.get(name)
    trial = Trial.build(RunSpec(algorithm=name, backend=backend, **SMALL), 1)
    states, roles = set(), set()
    for _ in range(steps):
        trial.step()
        assert all(isinstance(a, Action) for a in trial.actions)
        for a in trial.actions:
            if spec.message_type is None:
                assert a.broadcast is None
            elif a.broadcast is not None:
                assert isinstance(a.broadcast, spec.message_type)
        states.update(c.state for c in trial.controllers)
        roles.update(c.role for c in trial.controllers)
    assert states <= set(spec.states), states - set(spec.states)
    assert roles <= set(spec.roles), roles - set(spec.roles)
    assert set(spec.waiting) <= set(spec.states)
    assert set(spec.faults.targets) <= set(spec.roles)


def _bad_values(default) -> list:
    """Values no parameter of that default's type may take (numeric strings are parsed, as
    ``--param`` values come as text, so the strings here are not numbers)."""
    if isinstance(default, bool):
        return ["maybe", 2, None]
    if isinstance(default, int):
        return [0, -1, 1.5, "many", True, None, float("nan")]
    if isinstance(default, float):
        return [-1.0, float("nan"), float("inf"), "much", True, None]
    if isinstance(default, str):
        return ["no such choice", 1, None]
    raise AssertionError(f"no bad values known for {default!r}")


def check_parameters(name: str) -> None:
    """Every parameter field refuses bad values with a ConfigError naming it."""
    spec = registry.get(name)
    for f in dataclasses.fields(spec.params_type):
        default = getattr(spec.params_type(), f.name)
        for bad in _bad_values(default):
            with pytest.raises(ConfigError, match=rf"{name}\.{f.name}\b"):
                RunSpec(algorithm=name, params={name: {f.name: bad}})


def _trace(name: str, backend: str, seed: int) -> str:
    trial = Trial.build(RunSpec(algorithm=name, backend=backend, **SMALL), seed)
    h = hashlib.sha256()
    for _ in range(SMALL["steps"]):
        trial.step()
        h.update(trial.backend.poses().tobytes())
        h.update(trial.backend.carried().tobytes())
        h.update(repr([(c.state, c.role, int(c.item_type)) for c in trial.controllers]).encode())
        h.update(repr(trial.actions).encode())
    return h.hexdigest()


def check_deterministic(name: str, backend: str) -> None:
    """Gymnasium's determinism check: the same seed gives the same run, bit for bit."""
    assert _trace(name, backend, 3) == _trace(name, backend, 3)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name", registry.names())
def test_controller_acts_within_its_declarations(name, backend):
    check_acts(name, backend)


@pytest.mark.parametrize("name", registry.names())
def test_controller_validates_every_parameter(name):
    check_parameters(name)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name", registry.names())
def test_controller_runs_are_deterministic(name, backend):
    check_deterministic(name, backend)
