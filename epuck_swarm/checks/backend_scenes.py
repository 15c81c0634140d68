"""The hand-built backend scenes: each one shows one rule of ``contract.py`` on one body.

Where a discretised body cannot behave as the continuous one, ``contract.py`` says how each
behaves ("Backends:") and the scene holds the backend to exactly that, by the body it claims.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple, cast

import numpy as np

from ..contract import PROXIMITY_BEARINGS, STOP, Action, Kind, Message, Perception
from .scenes import ENGINE, SINK_X, Bench

SENSORS, PHYSICS = ENGINE.sensors, ENGINE.physics
#: The continuous body in cells: robot radius and item half side (contract.py's numbers).
RADIUS, HALF = 0.5, PHYSICS.item_size / 2
#: How far short of the true surfaces a continuous body stops: contacts start where the
#: shapes, each grown by ``physics.contact_margin`` radii, meet.
SHORT = 2 * PHYSICS.contact_margin * RADIUS


class Scene(NamedTuple):
    """A named scene: the function that runs it and the contract rule it shows."""

    run: Callable[[Bench], None]
    contract: str


#: Every scene by name, in the order they run.
SCENES: dict[str, Scene] = {}


def _scene(contract: str) -> Callable[[Callable[[Bench], None]], Callable[[Bench], None]]:
    """Register the decorated function as the scene of its name, showing ``contract``."""

    def add(run: Callable[[Bench], None]) -> Callable[[Bench], None]:
        SCENES[run.__name__] = Scene(run, contract)
        return run

    return add


def _go(b, actions, steps: int = 1):
    """Sense and act ``steps`` times; the perceptions of the last sense before acting."""
    for _ in range(steps):
        perceptions = b.sense()
        b.step(list(actions))
    return perceptions


def _sense(c: Bench, b) -> list[Perception]:
    """``b.sense()`` in a scene without destroyed robots: every robot has a Perception."""
    ps = b.sense()
    c.expect(all(p is not None for p in ps), "a robot not destroyed got no Perception (None)")
    return cast("list[Perception]", ps)


def _lattice_count(b) -> int:
    return int(np.count_nonzero(b.lattice()))


def _conserved(c: Bench, b) -> None:
    try:
        b.ledger.check(b.world_counts())
    except AssertionError as e:
        raise c.fail(str(e)) from None


class Token:
    """A payload no backend knows (the contract carries any controller's message type)."""


# --------------------------------------------------------------------- gripper and sinks
@_scene("Action.grip takes an item of that kind in reach (Perception.loadable); items conserved")
def grip_in_reach_takes_the_item(c: Bench) -> None:
    """A robot facing an adjacent P item grips it."""
    b = c.build([(9, 10, 0)], {(10, 10): Kind.P})
    c.expect(_sense(c, b)[0].loadable == {Kind.P}, "an item straight ahead is not loadable")
    b.step([Action(heading=None, grip=Kind.P)])
    c.expect(b.carried()[0] == Kind.P, "the grip took nothing")
    c.expect(
        b.world_counts()[Kind.P] == 0 and _lattice_count(b) == 0, "the item stayed on the lattice"
    )
    c.expect(b.ledger.carried[Kind.P] == 1, "the ledger does not count the carried item")
    _conserved(c, b)
    c.expect(_sense(c, b)[0].carrying == Kind.P, "Perception.carrying is not the gripped kind")


@_scene("Action.grip takes nothing out of reach or of another kind (Perception.loadable)")
def a_failed_grip_takes_nothing(c: Bench) -> None:
    """A grip of an item a free cell away, or of the wrong kind, takes nothing."""
    for c.variant, item, grip in (
        ("no reach", (11, 10), Kind.P),  # a free cell between
        ("other kind", (10, 10), Kind.NP),
    ):
        b = c.build([(9, 10, 0)], {item: Kind.P})
        p = _sense(c, b)[0]
        c.expect((Kind.P in p.loadable) is (item == (10, 10)), f"loadable is {set(p.loadable)}")
        c.expect(Kind.NP not in p.loadable, "NP loadable where there is none")
        b.step([Action(heading=None, grip=grip)])
        c.expect(b.carried()[0] == Kind.NOTHING, "the robot carries an item")
        c.expect(b.world_counts()[Kind.P] == 1, "the item left the lattice")
        _conserved(c, b)


@_scene(
    "Perception.loadable: on the grid any of the 8 neighbours, in the continuous world only "
    "the item in front"
)
def gripper_reaches_round_on_the_grid_and_ahead_in_the_continuous_world(c: Bench) -> None:
    """A grip of an item behind or diagonal to the robot: the bodies differ."""
    for c.variant, item in (("behind", (8, 10)), ("diagonal", (10, 11))):
        b = c.build([(9, 10, 0)], {item: Kind.NP})
        reaches = c.grid
        c.expect(
            (Kind.NP in _sense(c, b)[0].loadable) is reaches,
            f"the item is {'not ' if reaches else ''}loadable",
        )
        b.step([Action(heading=None, grip=Kind.NP)])
        c.expect(bool(b.carried()[0] == Kind.NP) is reaches, "the grip did not do as loadable")
        _conserved(c, b)


def _carrying(c: Bench, kind: Kind, y: int):
    """A robot in column SINK_X on row y that has gripped an item of ``kind``."""
    b = c.build([(SINK_X, y, 0)], {(SINK_X + 1, y): kind})
    b.step([Action(heading=None, grip=kind)])
    c.expect(b.carried()[0] == kind, "the robot could not grip the item next to it")
    return b


@_scene("Action.release at the sink of the item's own kind delivers it (Beacon.at_sink)")
def offload_at_its_own_sink_counts(c: Bench) -> None:
    """A robot on the P sink's row releases a P item: one delivery."""
    b = _carrying(c, Kind.P, y=1)
    p = _sense(c, b)[0]
    c.expect(p.sink_p.at_sink and not p.sink_np.at_sink, "at_sink wrong on the P sink's row")
    c.expect(p.beacon(Kind.P) is p.sink_p, "Perception.beacon(P) is not sink_p")
    b.step([Action(heading=None, release=True)])
    c.expect(b.carried()[0] == Kind.NOTHING, "the release kept the item")
    c.expect(b.ledger.delivered[Kind.P] == 1, "the delivery was not counted")
    _conserved(c, b)
    c.expect(_sense(c, b)[0].carrying == Kind.NOTHING, "Perception.carrying after the release")


@_scene(
    "Action.release counts only at the item's own sink; at_sink is true on the row next to "
    "the sink and false two rows away (Beacon.at_sink)"
)
def offload_elsewhere_is_refused(c: Bench) -> None:
    """An NP item at the P sink, or a P item two rows away, is kept."""
    for c.variant, kind, y in (("NP at the P sink", Kind.NP, 1), ("two rows away", Kind.P, 2)):
        b = _carrying(c, kind, y)
        p = _sense(c, b)[0]
        c.expect(p.sink_p.at_sink is (y == 1), f"sink_p.at_sink is {p.sink_p.at_sink}")
        c.expect(not p.sink_np.at_sink, "sink_np.at_sink is true")
        b.step([Action(heading=None, release=True)])
        c.expect(b.carried()[0] == kind, "the item was released")
        c.expect(sum(b.ledger.delivered.values()) == 0, "a delivery was counted")
        _conserved(c, b)


@_scene("Beacon: bearing from the heading and distance to the sink's centre")
def beacons_point_at_the_sink_centres(c: Bench) -> None:
    """A robot facing north reads both beacons."""
    b = c.build([(4, 12, 2)])  # heading north
    p = _sense(c, b)[0]
    assert c.world is not None
    for kind, beacon in ((Kind.P, p.sink_p), (Kind.NP, p.sink_np)):
        cx, cy = c.world.sink(kind).centre
        dx, dy = cx - 4.5, cy - 12.5
        c.close(f"the {kind.name} beacon's distance", beacon.distance, math.hypot(dx, dy))
        c.close(
            f"the {kind.name} beacon's bearing", beacon.bearing, math.atan2(dy, dx) - math.pi / 2
        )


# --------------------------------------------------------------------- communication
_MESSAGE = (
    "Message: a broadcast made in step t is heard once, in step t + 1, by every other robot "
    "not destroyed whose centre is within sensors.comm_radius (inclusive) of the sender's "
    "centre when it broadcast, measured from the receiver's centre and heading when it senses"
)


def _one(c: Bench, perception: Perception | None, who: str) -> Message:
    """The one message ``who`` heard."""
    if perception is None:
        raise c.fail(f"{who} got no Perception (None), it is not destroyed")
    c.expect(
        len(perception.messages) == 1,
        lambda: f"{who} heard {len(perception.messages)} messages, expected 1",
    )
    return perception.messages[0]


@_scene(_MESSAGE)
def broadcast_heard_next_step_inside_the_radius_only(c: Bench) -> None:
    """A standing sender; receivers at 3, exactly 5 (the radius) and 7 cells."""
    c.expect(SENSORS.comm_radius == 5.0, "the scene assumes the default comm_radius of 5")
    for c.variant, payload in (("object", Token()), ("falsy", 0)):
        # receivers 3 cells and exactly comm_radius (5) north of the sender, and 7 cells
        b = c.build([(10, 10, 0), (10, 13, 0), (10, 15, 2), (10, 17, 0)])
        c.expect(all(p.messages == () for p in _sense(c, b)), "messages before any broadcast")
        b.step([Action(heading=None, broadcast=payload), STOP, STOP, STOP])
        ps = _sense(c, b)
        c.expect(ps[0].messages == (), "the sender heard its own broadcast")
        c.expect(ps[3].messages == (), "a robot 7 cells away heard it")
        near, edge = _one(c, ps[1], "the robot 3 cells away"), _one(c, ps[2], "the robot at 5")
        c.expect(near.payload is payload and edge.payload is payload, "the payload changed")
        c.close("the distance at 3 cells", near.distance, 3.0)
        c.close("the distance at 5 cells", edge.distance, 5.0)
        c.close("the bearing south of an east-facer", near.bearing, -math.pi / 2)
        c.close("the bearing behind a north-facer", abs(edge.bearing), math.pi)
        b.step([STOP] * 4)
        c.expect(all(p.messages == () for p in _sense(c, b)), "a broadcast was heard twice")


@_scene(_MESSAGE)
def broadcast_from_a_moving_sender(c: Bench) -> None:
    """The sender drives east in the step it broadcasts: it is heard from where it sent."""
    # listener A 5 cells west (6 after the move: out of range), B 3 cells north (at another
    # bearing and distance after the move); all face east
    b = c.build([(10, 10, 0), (5, 10, 0), (10, 13, 0)])
    start = b.poses()[0].copy()
    token = Token()
    _go(b, [Action(heading=0.0, avoid=False, broadcast=token), STOP, STOP])
    ps = _sense(c, b)
    moved = float(b.poses()[0, 0] - start[0])
    c.expect(moved > 0.5, f"the sender moved {moved:.3f} cells east, the scene needs > 0.5")
    c.expect(ps[0].messages == (), "the sender heard its own broadcast")
    west, north = _one(c, ps[1], "the robot 5 cells west"), _one(c, ps[2], "the robot north")
    c.expect(west.payload is token and north.payload is token, "the payload changed")
    c.close("the distance from the sending place, 5 cells west", west.distance, 5.0)
    c.close("the bearing of the sending place, straight ahead", west.bearing, 0.0)
    c.close("the distance from the sending place, 3 cells north", north.distance, 3.0)
    c.close("the bearing of the sending place, to the right", north.bearing, -math.pi / 2)
    _go(b, [STOP] * 3)
    c.expect(all(p.messages == () for p in _sense(c, b)), "a broadcast was heard twice")


@_scene(_MESSAGE + "; a destroyed robot's action (its broadcast too) is ignored")
def a_destroyed_robot_neither_hears_nor_sends(c: Bench) -> None:
    """Robot 1 of three, destroyed, broadcasts and listens."""
    b = c.build([(10, 10, 0), (10, 12, 0), (10, 14, 0)])
    b.disable([1])
    b.sense()
    b.step([Action(heading=None, broadcast=Token()), Action(heading=None, broadcast=Token()), STOP])
    ps = b.sense()
    c.expect(ps[1] is None, "a destroyed robot got a Perception")
    m = _one(c, ps[2], "the robot 4 cells from the sender")  # robot 1's broadcast was ignored
    c.close("the distance to the live sender", m.distance, 4.0)


@_scene(
    "Backend.disable: a destroyed robot's carried item goes back on the lattice next to it "
    "(a free cell, no sink, within 3 cells), items conserved"
)
def a_destroyed_carrier_puts_its_item_down(c: Bench) -> None:
    """A robot that has just gripped an item is destroyed."""
    b = c.build([(9, 10, 0), (9, 12, 0)], {(10, 10): Kind.P})
    b.sense()
    b.step([Action(heading=None, grip=Kind.P), STOP])
    c.expect(b.carried()[0] == Kind.P, "the robot could not grip the item next to it")
    b.disable([0])
    c.expect(b.carried()[0] == Kind.NOTHING, "the wreck kept its item with free cells around")
    _conserved(c, b)
    lattice = np.asarray(b.lattice())
    cells = np.argwhere(lattice == Kind.P)
    c.expect(len(cells) == 1, f"{len(cells)} P items on the lattice, expected 1")
    x, y = cells[0].tolist()
    c.expect(max(abs(x - 9), abs(y - 10)) <= 3, f"the item went to ({x}, {y}), not near")
    ps = b.sense()
    c.expect(ps[0] is None and ps[1] is not None, "perceptions of the wreck and the other")


# --------------------------------------------------------------------- motion
@_scene(
    "Action.heading: a body never enters an obstacle; on the grid the move is refused, in "
    "the continuous world the robot drives up to contact and stops there"
)
def a_blocked_move_never_enters_the_obstacle(c: Bench) -> None:
    """A robot drives straight at an item and at a wall for 5 steps."""
    for c.variant, robot, items in (
        ("an item ahead", (9, 10, 0), {(10, 10): Kind.NP}),
        ("the west wall ahead", (0, 10, 4), {}),
    ):
        b = c.build([robot], items)
        start = b.poses()[0].copy()
        _go(b, [Action(heading=0.0, avoid=False)], steps=5)
        pose = b.poses()[0]
        c.expect(_lattice_count(b) == len(items), "the item moved or vanished")
        if c.grid:
            c.expect(pose[:2].tolist() == start[:2].tolist(), f"the robot moved to {pose[:2]}")
            continue
        c.close("the sideways slip", float(pose[1] - start[1]), 0.0, 1e-6)
        # it stops at the obstacle's face, up to the contact margins short of it
        if items:
            c.close(
                "the body's front",
                float(pose[0] + RADIUS),
                10.5 - HALF - SHORT / 2,
                SHORT / 2 + 0.01,
            )
        else:
            c.close(
                "the body's back at the wall", float(pose[0] - RADIUS), SHORT / 2, SHORT / 2 + 0.01
            )


@_scene(
    "Action.heading None (STOP): the grid robot stands at once; the continuous one brakes "
    "within the step (a hundredth of a cell) and stands from the next"
)
def stop_stands_still(c: Bench) -> None:
    """A robot stands, cruises 3 steps, brakes and stands."""
    b = c.build([(5, 10, 0)])
    start = b.poses()[0].copy()
    _go(b, [STOP], steps=3)
    c.expect(np.abs(b.poses()[0] - start).max() < 1e-9, "a robot at rest moved under STOP")
    _go(b, [Action(heading=0.0, avoid=False)], steps=3)
    cruising = b.poses()[0].copy()
    c.expect(cruising[0] - start[0] > 2.0, "3 steps at cruise speed went under 2 cells")
    _go(b, [STOP])
    braked = b.poses()[0].copy()
    coast = float(np.hypot(*(braked[:2] - cruising[:2])))
    c.expect(coast == 0.0 if c.grid else coast < 0.05, f"it coasted {coast:.4f} cells")
    _go(b, [STOP], steps=2)
    c.expect(np.abs(b.poses()[0] - braked).max() < 1e-9, "it moved after braking")


@_scene(
    "Perception.position and heading: exact on the grid, within 1 % of the distance "
    "travelled by odometry in the continuous world"
)
def path_integration_after_a_known_path(c: Bench) -> None:
    """A robot drives five cells east, turns left and drives three north."""
    b = c.build([(4, 6, 0)])
    start = b.poses()[0].copy()
    path = [0.0] * 5 + [math.pi / 2] + [0.0] * 3  # east five cells, turn left, north three
    travelled = 0.0
    last = start.copy()
    for bearing in path:
        _go(b, [Action(heading=bearing, avoid=False)])
        now = b.poses()[0].copy()
        travelled += math.hypot(*(now[:2] - last[:2]))
        last = now
    p = _sense(c, b)[0]
    true = last[:2] - start[:2]
    c.expect(true[0] > 3.5 and true[1] > 2.0, f"the path went to {true}, not east then north")
    error = math.hypot(p.position[0] - true[0], p.position[1] - true[1])
    heading_error = abs(math.remainder(p.heading - last[2], 2 * math.pi))
    if c.grid:
        c.expect(tuple(true) == (5.0, 4.0), f"the grid path went to {tuple(true)}")
        c.expect(p.position == (5.0, 4.0), f"the PI position is {p.position}, not (5, 4)")
        c.expect(heading_error < 1e-12, f"the PI heading is off by {heading_error}")
    else:
        c.expect(error < 0.01 * travelled, f"PI is {error:.4f} cells off after {travelled:.2f}")
        c.expect(heading_error < 0.01, f"the PI heading is off by {heading_error:.4f} rad")


# --------------------------------------------------------------------- sensors
@_scene(
    "Perception.camera: unoccluded objects within camera range, nearest first, with the "
    "centre's bearing and distance"
)
def camera_occlusion_and_range(c: Bench) -> None:
    """Items in line, one behind another, and one beyond camera range."""
    items = {(7, 10): Kind.P, (9, 10): Kind.NP, (7, 13): Kind.NP, (5, 16): Kind.P}
    b = c.build([(5, 10, 0)], items)
    seen = [(d.kind, round(d.distance, 6), round(d.bearing, 6)) for d in _sense(c, b)[0].camera]
    expected = [
        (Kind.P, 2.0, 0.0),  # in line, nearest
        (Kind.NP, round(math.hypot(2, 3), 6), round(math.atan2(3, 2), 6)),
    ]  # not seen: the NP item straight behind the P one, and the P item 6 cells north
    c.expect(seen == expected, f"the camera saw {seen}, expected {expected}")


@_scene("Perception.camera: robots are seen as ROBOT detections")
def camera_sees_robots_too(c: Bench) -> None:
    """Two robots two cells apart."""
    b = c.build([(5, 10, 0), (5, 12, 0)])
    cam = _sense(c, b)[0].camera
    c.expect(len(cam) == 1 and cam[0].kind == Kind.ROBOT, f"the camera saw {cam}")
    c.close("the robot's distance", cam[0].distance, 2.0)
    c.close("the robot's bearing", cam[0].bearing, math.pi / 2)


def _expected_reading(grid: bool, cells: int, diagonal: bool) -> float:
    """Perception.proximity for an item ``cells`` steps away (contract.py's formulas)."""
    step = math.sqrt(2) if diagonal else 1.0
    if grid:
        gap = (cells - 1) * step
    else:  # ray from the centre to the square's near corner or face, less the body
        gap = (cells - HALF) * step - RADIUS
    return 1.0 - gap / SENSORS.proximity_range


@_scene(
    "Perception.proximity: sensor j looks along PROXIMITY_BEARINGS[j] from the heading; "
    "k = 1 - g / proximity_range with the body's gap g"
)
def proximity_bearings_follow_the_heading(c: Bench) -> None:
    """An item in each neighbour direction q is seen by sensor (q - heading) mod 8 alone."""
    offsets = [(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1)]
    c.expect(
        PROXIMITY_BEARINGS == tuple(j * math.pi / 4 for j in range(8)),
        "the scene assumes the 8 equally spaced bearings",
    )
    for heading in (0, 2, 5):
        for q, (dx, dy) in enumerate(offsets):
            for cells in (1, 3):
                c.variant = f"heading {heading}, direction {q}, {cells} cells"
                b = c.build([(10, 10, heading)], {(10 + cells * dx, 10 + cells * dy): Kind.P})
                p = _sense(c, b)[0]
                j = (q - heading) % 8
                kinds = [Kind.P if i == j else Kind.NOTHING for i in range(8)]
                c.expect(list(p.proximity_kinds) == kinds, f"the kinds are {p.proximity_kinds}")
                expected = _expected_reading(c.grid, cells, diagonal=q % 2 == 1)
                c.close(f"sensor {j}'s reading", p.proximity[j], expected)
                c.close("the other sensors' readings", sum(p.proximity), p.proximity[j])
