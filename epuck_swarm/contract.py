"""The robot contract: what a robot senses each step and what it asks its body to do.

These are the only types that cross between a controller and a backend. Lengths are in cells
(one cell is one robot diameter) and time in steps (the time to cross one cell at cruise
speed), so a controller runs unchanged on the continuous and the grid backend. Angles are
radians, counter-clockwise positive; a *bearing* is measured from the robot's heading.

Both backends give a controller the same senses and the same body;
:func:`epuck_swarm.checks.check_backend` runs the same hand-built scenes on both (and
``tests/test_conformance.py`` runs it). Where a discretised body cannot behave as the
continuous one, the attribute's docstring below says how each backend behaves, under
"Backends:", and the conformance suite asserts exactly that.
"""

from __future__ import annotations

import math
from enum import IntEnum
from typing import Any, NamedTuple, Protocol, runtime_checkable


class Kind(IntEnum):
    """What a sensor can see. ``P`` and ``NP`` double as the two item types."""

    NOTHING = 0
    P = 1
    NP = 2
    ROBOT = 3
    WALL = 4


# Enum members as module constants: ``Kind.X`` is a slow class-attribute lookup in the
# per-robot, per-step path (about 0.17 us each on Python 3.11).
_P = Kind.P


ITEM_KINDS = (Kind.P, Kind.NP)

#: Bearings of the 8 proximity sensors of the source's robot (radians from the heading):
#: equally spaced, every 45 degrees from straight ahead (algorithms.md §2); on the grid they are
#: exactly the 8 neighbour directions. A Perception carries its body's own bearings
#: (``Perception.proximity_bearings``): the real e-puck's ring is not regular
#: (``sensors.ring``, ``config.EPUCK_RING``).
PROXIMITY_BEARINGS = tuple(j * math.pi / 4.0 for j in range(8))


class Detection(NamedTuple):
    """One object seen by the camera (unoccluded, within range).

    The small value types here are NamedTuples: immutable like frozen dataclasses, but built
    in less than half the time, and backends build thousands per step.

    Attributes:
        kind: ``P``, ``NP`` or ``ROBOT``.
        bearing: direction to the object's centre from the heading (rad).
        distance: centre-to-centre distance (cells).
    """

    kind: Kind
    bearing: float
    distance: float


class Beacon(NamedTuple):
    """A sink beacon as sensed by a robot.

    Attributes:
        bearing: direction to the sink's centre from the heading (rad).
        distance: distance to the sink's centre (cells).
        at_sink: whether the robot is close enough to offload into this sink. Both
            backends: true on the row of cells next to the sink, false two rows away.
            Backends: on the grid, the robot's cell is on or 8-adjacent to a cell of the
            sink; in the continuous world, the robot's centre is within
            ``physics.sink_reach`` (1 cell) of the sink's rectangle.
    """

    bearing: float
    distance: float
    at_sink: bool


class Message(NamedTuple):
    """A broadcast heard this step, with where its sender is (a range-and-bearing reading).

    Delivery is the same on both backends: a broadcast made in step t (``Action.broadcast``)
    is heard once, in the Perceptions of step t + 1, by every other robot not destroyed whose
    centre is within ``sensors.comm_radius`` of the sender's centre; never by the sender. The
    backends differ only in where the centres are: on the grid they are cell centres (so
    distances are lattice distances such as 3 or sqrt 2) and the bearing is measured from
    the receiver's 45-degree heading; in the continuous world they are the bodies' true
    positions, the sender's taken when it broadcast and the receiver's when it senses.

    Attributes:
        payload: what the sender broadcast, of its controller's declared ``message_type``
            (``ControllerSpec``); the backends carry it unread.
        bearing: direction to the sender from the receiver's heading (rad).
        distance: distance to the sender (cells).
    """

    payload: Any
    bearing: float
    distance: float


class Perception(NamedTuple):
    """A robot's whole sensor snapshot for one step.

    Immutable, like every type of the contract. A NamedTuple, as they are: a backend builds
    hundreds of these per step, and a tuple is made in a quarter of the time of a frozen
    dataclass (0.25 against 1.0 us here), which is most of the grid backend's sensing cost.

    Attributes:
        proximity: the 8 distance-sensor readings k_j in [0, 1] (0 nothing in range, 1 touching),
            in the order of :data:`PROXIMITY_BEARINGS`: k = 1 - g / ``sensors.proximity_range``
            for the gap g to the nearest object along sensor j's direction, 0 beyond range.
            Backends: in the continuous world g is the free distance along the sensor's ray
            from the body's surface to the object's (an item is a square of
            ``physics.item_size``), so an item in the next cell reads 1 - (1 - 0.25 - 0.5) / 5
            = 0.95; on the grid the sensor looks along neighbour direction j and g is the
            free cells between the robot's cell and the object's, times the step (1, or
            sqrt 2 diagonally), so an object in the next cell reads 1.
        proximity_kinds: what each distance sensor sees.
        camera: unoccluded objects within camera range, nearest first, with the bearing and
            the distance of the object's centre; an object is occluded when the line of
            sight between the centres crosses another occupied cell. The same on both
            backends (on the grid, robots stand on cell centres).
        loadable: item kinds the gripper could take right now. Backends: on the grid, the
            kinds of the items in the 8 neighbouring cells, behind and diagonal ones included
            (a grid robot turns on the spot within its step); in the continuous world, the
            items in front: centre within ``physics.gripper_reach`` beyond the body's surface
            and within ``physics.gripper_half_angle`` of the heading, so only the next cell
            straight ahead.
        sink_p: the beacon of the P sink.
        sink_np: the beacon of the NP sink.
        carrying: the kind of the carried item, or ``NOTHING``.
        position: the path-integration estimate of the robot's position (cells) in its own
            compass frame, whose origin is where the robot started. Backends: without
            ``physics.odometry_noise`` it is exact on the grid (the cell offset from the start
            cell); in the continuous world it comes from wheel odometry, within 1 % of the
            distance travelled.
        heading: the path-integration estimate of the heading in the same frame (rad); exact
            on the grid, from odometry in the continuous world.
        messages: broadcasts heard this step.
        proximity_raw: the 8 distance sensors' readings in their own units, in the order
            of ``proximity_bearings``: k itself with the source's linear response, the
            infrared ADC's counts (0-4095, higher is nearer, about 67 with nothing in
            range) with the e-puck's (``sensors.response``). For controllers written as
            e-puck programmers write them; the grid gives k.
        proximity_bearings: the distance sensors' bearings (rad from the heading), the
            order of ``proximity``: :data:`PROXIMITY_BEARINGS`, or the real e-puck's ring
            (``sensors.ring``).
        senses: the senses beyond these that the controller declares
            (``ControllerSpec.senses``), measured on demand at this same instant: a
            :class:`~epuck_swarm.backends.senses.RobotSenses` (camera image columns, a
            forward range, floor, motion, wheel angles); None when none is declared.
            Continuous backend only.
    """

    proximity: tuple[float, ...]
    proximity_kinds: tuple[Kind, ...]
    camera: tuple[Detection, ...]
    loadable: frozenset[Kind]
    sink_p: Beacon
    sink_np: Beacon
    carrying: Kind
    position: tuple[float, float]
    heading: float
    messages: tuple[Message, ...] = ()
    proximity_raw: tuple[float, ...] = ()
    proximity_bearings: tuple[float, ...] = PROXIMITY_BEARINGS
    senses: Any = None

    def beacon(self, kind: Kind) -> Beacon:
        """The beacon of the sink for items of ``kind``."""
        return self.sink_p if kind == _P else self.sink_np

    def nearest(self, kind: Kind) -> Detection | None:
        """The nearest camera detection of ``kind``, or None."""
        for d in self.camera:
            if d.kind == kind:
                return d
        return None


class Action(NamedTuple):
    """What a controller asks of its body for one step.

    A NamedTuple rather than a frozen dataclass: every robot builds one every step, and a
    frozen dataclass's ``__init__`` costs twice as much (2.1 against 0.9 us here), a third of
    the grid backend's whole per-robot budget.

    Attributes:
        heading: the global attractor as a bearing from the current heading (rad); None stops.
            A body never enters an obstacle (an item, a robot, a wall). Backends: on the grid
            a move into an occupied cell is refused and the robot stays on its cell; in the
            continuous world the robot drives up to contact and stops there (contacts start
            within twice ``physics.contact_margin`` of the true surfaces). After ``STOP``
            the grid robot stands at once; the continuous one brakes within that step (it
            coasts about a hundredth of a cell) and stands from the next.
        speed: fraction of cruise speed in [0, 1].
        avoid: steer around obstacles with the flocking attractors; off when driving straight
            at an item to grip it.
        grip: grip an item of this kind if one is in reach (``NOTHING``: no grip).
        release: offload the carried item; it counts only at the sink of its own kind.
        broadcast: a payload to broadcast to robots within the communication radius (see
            :class:`Message`); its type is the controller's own (``ControllerSpec.
            message_type``). None broadcasts nothing; any other value, even a falsy one, is
            sent.
        target: with ``avoid`` off, the distance (cells) to the object driven at, if known.
            The continuous body then still steers around whatever lies nearer than that
            object: its camera sees through gaps between items that its body cannot pass.
            On the grid a seen object has a free line of sight, so the approach is straight
            and this is ignored.
        wheels: the left and right wheel speeds (rad/s), or None. Set (:func:`wheels`),
            they drive the body directly for this step, clipped at the wheels' limit
            (``body.max_wheel_speed`` / ``body.wheel_radius``, 6.29 rad/s), and
            ``heading``, ``speed``, ``avoid`` and ``target`` are ignored: no heading
            controller, no brake, no flocking attractors, only the physics' contacts.
            Continuous backend only: a controller that uses them declares
            ``ControllerSpec.backends = ("continuous",)``.
    """

    heading: float | None
    speed: float = 1.0
    avoid: bool = True
    grip: Kind = Kind.NOTHING
    release: bool = False
    broadcast: Any = None
    target: float | None = None
    wheels: tuple[float, float] | None = None


STOP = Action(heading=None)

_new_tuple = tuple.__new__
_NO_GRIP = Kind.NOTHING


def steer(bearing: float) -> Action:
    """``Action(heading=bearing)``: cruise towards ``bearing``, avoiding obstacles.

    Nearly every robot asks for this every step, so it is built straight from its fields
    (0.35 us here) rather than through the NamedTuple's constructor with keywords (0.85 us).
    """
    return _new_tuple(Action, (bearing, 1.0, True, _NO_GRIP, False, None, None, None))


def drive_at(bearing: float, distance: float | None = None) -> Action:
    """``Action(heading=bearing, avoid=False, target=distance)``: cruise at an object.

    ``distance`` is how far the object is (cells), when the robot knows it (see
    :attr:`Action.target`). Built like :func:`steer`.
    """
    return _new_tuple(Action, (bearing, 1.0, False, _NO_GRIP, False, None, distance, None))


def wheels(left: float, right: float, broadcast: Any = None) -> Action:
    """Drive the wheels at ``left`` and ``right`` rad/s this step (:attr:`Action.wheels`)."""
    return Action(heading=None, broadcast=broadcast, wheels=(float(left), float(right)))


@runtime_checkable
class Controller(Protocol):
    """A robot's decision-maker: sees only a Perception, returns an Action, once per step.

    ``state``, ``role`` and ``item_type`` are read by observers (recorder, viewer) only; the
    task rules never look at them. Read-only here: a plain attribute, a class attribute or a
    property all satisfy them.
    """

    @property
    def state(self) -> str:
        """The current state's name."""
        ...

    @property
    def role(self) -> str:
        """The current role's name."""
        ...

    @property
    def item_type(self) -> Kind:
        """The item type the robot forages now."""
        ...

    def act(self, perception: Perception) -> Action:
        """Decide this step's action."""
        ...


def new_perception(
    proximity,
    proximity_kinds,
    camera,
    loadable,
    sink_p,
    sink_np,
    carrying,
    position,
    heading,
    messages=(),
    proximity_raw=(),
    proximity_bearings=PROXIMITY_BEARINGS,
    senses=None,
) -> Perception:
    """A Perception from its fields in order, for backends' hot loops (no keyword handling)."""
    return _new_tuple(
        Perception,
        (
            proximity,
            proximity_kinds,
            camera,
            loadable,
            sink_p,
            sink_np,
            carrying,
            position,
            heading,
            messages,
            proximity_raw,
            proximity_bearings,
            senses,
        ),
    )
