"""Engine configuration: frozen dataclasses with units, validated on construction.

Lengths the controllers see are in cells and times in steps; the physical body is in SI
units. Every parameter the source leaves unpublished is a named field here (or in a
controller's own parameter class) with its default and the reason for it.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Annotated, Any

from .contract import PROXIMITY_BEARINGS
from .errors import ConfigError
from .validation import above, at_least, between, check, field_kind, one_of
from .world import DEFAULT_CELL_SIZE

#: A field of view (rad): (0, 2 pi], a value a rounding error above 2 pi counting as 2 pi.
_TURN = above(0, high=2 * math.pi, unit="radians", slack=1e-9)


@dataclass(frozen=True)
class Body:
    """The e-puck body (facts/epuck.md: ARGoS and Webots models).

    Attributes:
        radius: body radius (m); 0.035 as in ARGoS.
        axle: wheel separation (m); 0.053 as in ARGoS.
        wheel_radius: (m); 0.0205.
        max_wheel_speed: wheel rim speed limit (m/s); 6.28 rad/s x 0.0205 m = 0.129.
        mass: (kg); 0.152 as in Enki.
    """

    radius: Annotated[float, above(0)] = 0.035
    axle: Annotated[float, above(0)] = 0.053
    wheel_radius: Annotated[float, above(0)] = 0.0205
    max_wheel_speed: Annotated[float, above(0)] = 0.129
    mass: Annotated[float, above(0)] = 0.152

    def __post_init__(self):
        check(self, "body")


#: The source's distance-sensor ring: 8 sensors every 45 degrees from straight ahead
#: (``contract.PROXIMITY_BEARINGS``, algorithms.md §2).
REGULAR_RING = PROXIMITY_BEARINGS
#: The real e-puck's 8 infrared sensors (rad from the heading, counter-clockwise): ARGoS's
#: e-puck model lists 17, 50, 90, 150, 210, 270, 310 and 343 degrees; Webots' and Enki's
#: agree within a few degrees (facts/epuck.md).
EPUCK_RING = tuple(math.radians(d) for d in (17.0, 50.0, 90.0, 150.0, 210.0, 270.0, 310.0, 343.0))
#: The e-puck's infrared response, Webots' ``E-puckDistanceSensor.proto`` lookup table: rows
#: of (distance from the sensor in m, reading in the 12-bit ADC's counts 0-4095, relative
#: standard deviation of its Gaussian noise). Linear between rows; beyond the last row the
#: reading is the last row's (the ambient level a sensor reads with nothing in front).
EPUCK_IR_TABLE = (
    (0.0, 4095.0, 0.002),
    (0.005, 2133.33, 0.003),
    (0.01, 1465.73, 0.007),
    (0.015, 601.46, 0.0406),
    (0.02, 383.84, 0.01472),
    (0.03, 234.93, 0.0241),
    (0.04, 158.03, 0.0287),
    (0.05, 120.0, 0.04225),
    (0.06, 104.09, 0.03065),
    (0.07, 67.19, 0.04897),
)
#: The e-puck camera's horizontal field of view (rad) and width (pixels): Webots' PROTO.
EPUCK_CAMERA_FOV = 0.84
EPUCK_CAMERA_PIXELS = 52
#: The fewest pixels an item's image must span to be told apart as a coloured blob. Ours,
#: not a measured figure: one pixel is noise and two are an edge, so three.
EPUCK_BLOB_PIXELS = 3
#: The range-and-bearing board's range (m): ARGoS's e-puck model's default.
EPUCK_RAB_RANGE = 0.8


def epuck_camera_range(item_size: float = 0.5) -> float:
    """How far (cells) an item of ``item_size`` cells still spans EPUCK_BLOB_PIXELS pixels.

    An item of side s at distance d spans s / d rad, and a pixel is fov / width rad, so
    d = s / (blob_pixels x fov / width): 10.3 cells (0.72 m) for half-cell items.
    """
    return item_size / (EPUCK_BLOB_PIXELS * EPUCK_CAMERA_FOV / EPUCK_CAMERA_PIXELS)


@dataclass(frozen=True)
class Sensors:
    """Sensor ranges, in cells (robot diameters), following the source (algorithms.md §2).

    Two presets (:meth:`preset`): ``source``, the source's idealised robot (the defaults
    below, so results compare with the thesis), and ``epuck``, the real robot's senses
    (facts/epuck.md). ``--param sensors.model=epuck`` starts every sensor field from the
    ``epuck`` preset, and any other ``sensors.*`` given with it overrides the preset's
    value, so one sense at a time can be swapped back.

    Attributes:
        model: the preset the other fields started from (``source`` or ``epuck``); stated
            in ``run --json``. The grid backend runs only ``source`` sensors.
        ring: the distance sensors' bearings: ``regular`` (every 45 degrees, the source's and
            the grid's neighbour directions) or ``epuck`` (:data:`EPUCK_RING`).
        response: how a distance sensor's reading follows the gap g to what it sees:
            ``linear`` (the source's k = 1 - g / range, noiseless unless
            ``proximity_noise``) or ``ir`` (the e-puck's infrared curve with its noise,
            :data:`EPUCK_IR_TABLE`, in ADC counts; k is then the gap the controller's
            calibration reads back from the noisy count, so k carries the sensor's noise).
        proximity_range: distance-sensor range measured from the body surface (cells); the
            source's 5 robot sizes.
        camera_range: camera range, centre to centre (cells); the source's 5 robot sizes.
        camera_fov: camera field of view (rad); 2 pi is the source's 360-degree camera, less
            gives a forward cone.
        camera_rays: rays cast over the field of view; 72 over 360 degrees (5-degree steps)
            are 0.44 cells apart at the full 5-cell range, less than an item's half-cell side,
            so every unoccluded item in range is hit by at least one ray.
        comm_radius: local broadcast radius (cells); the source's 5 robot sizes.
        proximity_noise: standard deviation of Gaussian noise added to each k_j (then kept in
            [0, 1]); 0 is the source's noiseless sensor.
        camera_occluder: the side of the square around an item's cell centre that hides
            what lies behind it from the continuous camera (cells). 1: its whole cell, as on
            the source's grid, so an item is seen only across free cells. An item's body is
            half a cell (``physics.item_size``), and with 0.5 the camera saw through gaps the
            body could never pass: robots drove at items behind other items until the grip
            timed out (scenario B, 3,000 steps: E_P 0.011 with 0.5, 0.136 with 1).
    """

    model: Annotated[str, one_of("source", "epuck")] = "source"
    ring: Annotated[str, one_of("regular", "epuck")] = "regular"
    response: Annotated[str, one_of("linear", "ir")] = "linear"
    proximity_range: Annotated[float, above(0)] = 5.0
    camera_range: Annotated[float, above(0)] = 5.0
    camera_fov: Annotated[float, _TURN] = 2 * math.pi
    camera_rays: Annotated[int, between(1, 4096)] = 72
    comm_radius: Annotated[float, above(0)] = 5.0
    proximity_noise: Annotated[float, at_least(0)] = 0.0
    camera_occluder: Annotated[float, above(0)] = 1.0

    def __post_init__(self):
        check(self, "sensors")
        if self.response == "ir" and abs(self.proximity_range * DEFAULT_CELL_SIZE - _IR_END) > 1e-9:
            raise ConfigError(
                "sensors.proximity_range",
                self.proximity_range,
                f"{_IR_END / DEFAULT_CELL_SIZE:g} with sensors.response = ir (the infrared "
                f"table ends at {_IR_END} m)",
            )

    @property
    def bearings(self) -> tuple[float, ...]:
        """The distance sensors' bearings (rad from the heading), by ``ring``."""
        return EPUCK_RING if self.ring == "epuck" else REGULAR_RING

    @staticmethod
    def preset(model: str) -> Sensors:
        """The sensors of ``model``: ``source`` (the defaults) or ``epuck``.

        The ``epuck`` preset, in cells of one e-puck diameter (0.07 m): the real ring
        (:data:`EPUCK_RING`); the infrared response to its table's end, 0.07 m = 1 cell
        (:data:`EPUCK_IR_TABLE`); a forward camera of :data:`EPUCK_CAMERA_FOV` rad, one ray
        per pixel column, seeing an item while it spans :data:`EPUCK_BLOB_PIXELS` pixels
        (:func:`epuck_camera_range`); range-and-bearing messages within
        :data:`EPUCK_RAB_RANGE` = 11.4 cells.
        """
        if model == "source":
            return Sensors()
        if model != "epuck":
            raise ConfigError("sensors.model", model, "source, epuck")
        return Sensors(
            model="epuck",
            ring="epuck",
            response="ir",
            proximity_range=_IR_END / DEFAULT_CELL_SIZE,
            camera_range=epuck_camera_range(),
            camera_fov=EPUCK_CAMERA_FOV,
            camera_rays=EPUCK_CAMERA_PIXELS,
            comm_radius=EPUCK_RAB_RANGE / DEFAULT_CELL_SIZE,
        )


_IR_END = EPUCK_IR_TABLE[-1][0]


@dataclass(frozen=True)
class Navigation:
    """The flocking-attractor obstacle avoidance (algorithms.md §3).

    Attributes:
        avoid_weight: lambda in d_q = lambda kappa_q + (1 - lambda) iota_q; 0.5 in the source.
        field_of_view: f, the width of the fan of candidate directions around the global
            attractor (rad). Unpublished; pi (the half-plane ahead of the goal) so that a robot
            can slide along a wall lying across its path.
        depth: eta, how far clarity looks along each direction (cells). Unpublished; the
            distance-sensor range (5 cells).
        candidates: number of candidate directions spread over the field of view (odd, so the
            goal direction itself is one). 9 gives 22.5-degree steps over pi.
        stop_clarity: when even the best direction is this blocked (kappa), the robot turns
            to the clearest direction of the whole circle instead of driving into contact
            (continuous backend; not while driving straight at an item to grip it).
        avoid_robots: which other robots the continuous e-puck steers around: ``stopped``
            (default) avoids robots that are not driving (waiting, dancing, offloading,
            destroyed) and meets driving ones as bodies that slide past each other; ``all``
            avoids every robot like an item. A driving robot is gone a moment later, and a
            crowd in which each robot steers around all the others zig-zags and jams at the
            nest: scenario B, honey bee, 600 steps, seeds 1-2, 240 NP items delivered with
            ``all`` against 390 with ``stopped`` (docs/continuous.md). The grid ignores it.
        still_distance: a continuous robot that asked to drive and moved less than this over
            a step stood still (cells). 0.1: the stuck measure's threshold
            (``motion.STUCK_DISTANCE``).
        backoff_after: after this many steps in a row standing still while driving (and
            avoiding obstacles, so not while driving at an item to grip it), a continuous
            robot stops trusting the robots it pushes against to move away: for
            ``backoff_steps`` steps it drives the way with the most room over the whole
            circle, every robot counted as an obstacle, in place of its controller's
            heading. 0 turns it off. Pushing is how driving robots pass each other
            (``avoid_robots``), but a crowd pushing into a crowd, or two robots meeting dead
            on the line between their centres, never clears: Lambda = 100, c = 1, honey bee,
            600 steps, stuck share 86.5 % without, 9 % with (docs/continuous.md). 2: a turn
            on the spot, which leaves the centre where it was, never lasts a whole step, so
            two still steps mean a robot is held. It is the continuous counterpart of the
            grid's ``grid.swap``; a real e-puck held in a crowd would see it with its IR ring.
        backoff_steps: how long the back-off lasts (steps). 20: about 17 s, long enough for
            a crowd's rim to open (5 and 10 steps left the same nest 34 % and 18 % stuck).
        approach_margin: a continuous robot driving at a seen item steers around what lies
            nearer than the item's closest corner less this margin (cells), and ignores what
            lies beyond, which may be the item itself.
        escape: how a blocked continuous robot chooses its way out, over the whole circle:
            ``attractor`` (default) by the flocking attractors again (directness measured
            against the goal over half a turn) among the directions not blocked themselves,
            so that a robot in a bent tunnel backs out round the bend towards home;
            ``clearest`` the direction with the most room, which in a tunnel is often back
            into its dead end.
    """

    avoid_weight: Annotated[float, between(0, 1)] = 0.5
    field_of_view: Annotated[float, _TURN] = math.pi
    depth: Annotated[float, above(0)] = 5.0
    candidates: Annotated[int, at_least(1, odd=True)] = 9
    stop_clarity: Annotated[float, between(0, 1)] = 0.97
    avoid_robots: Annotated[str, one_of("stopped", "all")] = "stopped"
    still_distance: Annotated[float, above(0, high=1, unit="cells")] = 0.1
    backoff_after: Annotated[int, between(0, 1000, unit="steps")] = 2
    backoff_steps: Annotated[int, between(0, 1000, unit="steps")] = 20
    approach_margin: Annotated[float, between(0, 5, unit="cells")] = 0.1
    escape: Annotated[str, one_of("attractor", "clearest")] = "attractor"

    def __post_init__(self):
        check(self, "navigation")


@dataclass(frozen=True)
class Physics:
    """The continuous backend's physics and task geometry.

    Attributes:
        cruise_speed: forward speed when the way is clear (m/s); 0.1, below the 0.129 wheel
            limit so the robot can still turn while cruising. With ``step_cells`` it fixes the
            time mapping: one step is the time to cover ``step_cells`` cells at this speed.
        ticks_per_step: physics ticks per controller step; 7 gives 0.12 s ticks (1.2 cm per
            tick at cruise speed).
        solver_iterations: Chipmunk's contact iterations per tick.
        collision_slop: allowed overlap before contacts push back (m); Chipmunk's default 0.1
            assumes pixels (facts/pymunk.md), so a fifth of a millimetre here.
        item_size: side of an item's square (cells). Half a cell leaves a free lattice cell
            between two items wide enough for a robot.
        gripper_reach: how far the gripper reaches beyond the body surface to an item's centre
            (cells).
        gripper_half_angle: half-width of the gripper's cone in front of the robot (rad).
        sink_reach: a robot offloads when its centre is within this distance of its sink's
            cells (cells).
        turn_gain: heading controller gain (1/s): commanded turn rate per radian of error.
        replan_every: ticks between flocking-attractor decisions. 7 (with 7 ticks per step)
            decides once per step, the source's decision rate, while the heading controller
            and the brake run every tick; 1 decides every tick.
        drive_force: the most force the wheels exert to follow the commanded velocity (N).
            1: enough to reach cruise speed within one substep (1 N x 17 ms / 0.152 kg =
            0.11 m/s), far below what contacts resist. Twice that drives a crowd into
            itself: 500 robots at the nest pressed pairs 0.12 radii deep, and 1.5 N to 0.104
            (docs/continuous.md, "The physics step"). The weaker motor delivers a little
            more: +0.009 continuous E_P over the cross-validation design against the engine
            at 14 substeps and 2 N (docs/continuous.md, "Engine speed").
        drive_torque: the same for the commanded turn rate (N m), through the gear joint
            of a loaded robot, whose item's contacts resist its turning. 0.05: a loaded
            e-puck turns its item against a tunnel's walls; with half that, loaded desert
            ants stuck more in scenario B's tunnels and delivered less (E_P 0.854 against
            0.893, seeds 1-6; docs/continuous.md, "The physics step").
        brake_horizon: the robot slows so that it would cover its clear distance ahead in no
            less than this time (s), as an e-puck's proximity-driven speed control does; it
            keeps contacts gentle so bodies never sink into each other.
        substep_travel: the most a robot may travel in one physics substep, as a fraction of
            its radius; sets the substeps per tick. 0.05: 7 substeps of 17 ms, which with the
            contact margin keep every overlap under 5 % of the radius in the packed nest and
            under 7 % in a 500-robot crowd (docs/continuous.md, "The physics step"); the
            physics costs about half of what 14 substeps (0.025) cost.
        odometry_noise: relative standard deviation of each wheel's measured displacement per
            tick; 0 gives exact path integration.
        reverse: ``confined`` (default): the wheels turn both ways, as an e-puck's do; a
            loaded robot whose way lies behind it and that cannot turn on the spot (its
            item would hit an item or a wall) backs towards it, its back leading, and keeps
            backing while there is room behind it, until it has room to turn (a robot that
            drove back into the pocket would meet the same choice again, and in a bent
            tunnel go to and fro for ever). ``never``: it only drives forwards and turns on
            the spot, and a loaded robot that has dug into a pocket stays wedged there
            (loaded robots stuck in 78 % of their homing steps in scenario B).
        carry_offset: distance from the body's centre to the carried item's centre,
            straight ahead (cells). 0.75: the gripper holds the item against the front of
            the body (radius 0.5 plus the item's half side 0.25), as a front gripper does.
        turn_margin: clearance kept around the farthest corner of a loaded robot's item
            when deciding whether it can turn on the spot (cells).
        contact_margin: how far every shape reaches beyond the true body, as a fraction of
            the robot radius; the allowed overlap (``collision_slop``) grows by twice this,
            so contacts start that much before two bodies touch and push back only once
            they overlap. Chipmunk makes a contact only once two shapes overlap, so without
            a margin a first contact overshoots by one substep's relative travel. 0.04 (1.4
            mm): with 7 substeps and ``drive_torque`` 0.05 it keeps the overlap bounds over
            whole trials; 0.035 did not (docs/continuous.md, "The physics step").
        collision_bias: the fraction of an overlap Chipmunk leaves uncorrected after one
            second (its ``collision_bias``; the default is Chipmunk's own, 0.9^60 with 0.9
            in single precision as Chipmunk computes it).
        gear_joints: which robots turn through a gear joint of bounded torque
            (``drive_torque``): ``loaded`` (default), the robots that carry an item, whose
            square feels torques from its contacts; a bare disc's frictionless contacts
            pass through its centre, so it feels none and is turned by setting its turn
            rate. ``all`` gives every robot one.
        step_cells: the time mapping: one source step is the time a robot at cruise speed
            needs to cover this many cells. A grid step moves a robot to one of its 8
            neighbours, 1 cell away orthogonally and sqrt 2 diagonally, so over the
            directions a robot heads in a step covers (1 + sqrt 2) / 2 = 1.207 cells on
            average (measured: 1.22 cells per step for the grid's random walk in the open;
            ``epuck-swarm bench --time-mapping``). 1 is one cell per step.
        tick_seconds: the length of a physics tick (s), when a controller fixes it: 0 (the
            default) makes a tick the step's share (the step's time over
            ``ticks_per_step``); above 0 a tick lasts exactly this long and a step is
            ``ticks_per_step`` ticks, ``step_cells`` then unused. A Webots controller
            (``--webots``, docs/webots.md) sets it to its basic time step: one tick, one
            basic time step.
    """

    cruise_speed: Annotated[float, above(0)] = 0.1
    ticks_per_step: Annotated[int, between(1, 1000)] = 7
    solver_iterations: Annotated[int, between(1, 1000)] = 10
    collision_slop: Annotated[float, above(0)] = 0.0002
    item_size: Annotated[float, above(0, high=1, high_open=True)] = 0.5
    gripper_reach: Annotated[float, above(0)] = 0.6
    gripper_half_angle: Annotated[float, above(0)] = 0.6
    sink_reach: Annotated[float, above(0)] = 1.0
    turn_gain: Annotated[float, above(0)] = 4.0
    replan_every: Annotated[int, between(1, 1000)] = 7
    drive_force: Annotated[float, above(0)] = 1.0
    drive_torque: Annotated[float, above(0)] = 0.05
    brake_horizon: Annotated[float, above(0)] = 0.3
    substep_travel: Annotated[float, above(0)] = 0.05
    odometry_noise: Annotated[float, at_least(0)] = 0.0
    reverse: Annotated[str, one_of("confined", "never")] = "confined"
    carry_offset: Annotated[float, between(0, 1, unit="cells")] = 0.75
    turn_margin: Annotated[float, between(0, 1, unit="cells")] = 0.02
    contact_margin: Annotated[float, between(0, 0.5, note="a fraction of the radius")] = 0.04
    collision_bias: Annotated[float, above(0, high=1, high_open=True)] = (
        0.89999997615814208984375**60
    )
    gear_joints: Annotated[str, one_of("loaded", "all")] = "loaded"
    step_cells: Annotated[float, above(0)] = (1.0 + math.sqrt(2.0)) / 2.0
    tick_seconds: Annotated[float, between(0, 1, unit="s")] = 0.0

    def __post_init__(self):
        check(self, "physics")


_TIE = "a tie-break must never outweigh a real difference of d_q"


@dataclass(frozen=True)
class GridOptions:
    """The grid backend's own choices, where the source does not fix the discretisation.

    Ignored by the continuous backend. Set with ``--param grid.<name>=<value>``.

    Attributes:
        skip_blocked: an occupied neighbour (kappa = 1) is a direction the robot cannot take
            on the grid, so the flocking attractors choose among the free directions of the
            field of view and stay put only when all are blocked. False takes the literal
            minimum d_q even when it points at an occupied cell (the robot then waits).
        tie_break: weight of |offset| added to d_q so that equal d_q go to the direction
            nearest the goal (small enough never to override a real difference).
        beacon_cache: how many (cell, heading) beacon pairs to keep before the cache is
            cleared; bounds memory on the largest arenas.
        swap: two blocked robots that push against each other (each wants the other's cell,
            or a cell within 45 degrees of it) trade cells. The source is silent on how
            robots pass; two e-pucks meeting head-on slide past each other, which one cell
            per robot cannot show. Without it the nest gridlocks once the start block is
            full: at Lambda = 500, c = 1 the rim robots load within steps and turn home into
            the block, and 97 % of robot-steps are refused moves (docs/calibration.md).
        cut_corners: a robot may move diagonally between its two orthogonal neighbours on
            that side when both hold an item (or a wall). The source's grid only asks for a
            free target cell, so True. An e-puck cannot: the corners of two such items are
            0.71 cells apart (``physics.item_size`` = 0.5), less than its body's width, and
            at p = 0.5 free cells percolate through 8-connected moves but not 4-connected
            ones. False forbids the move, to measure what the grid gains by it
            (docs/cross-validation.md).
    """

    skip_blocked: bool = True
    tie_break: Annotated[float, between(0, 1e-3, note=_TIE)] = 1e-6
    beacon_cache: Annotated[int, at_least(1)] = 200_000
    swap: bool = True
    cut_corners: bool = True

    def __post_init__(self):
        check(self, "grid")


@dataclass(frozen=True)
class Engine:
    """Everything about the robots' bodies and senses, by section."""

    body: Body = field(default_factory=Body)
    sensors: Sensors = field(default_factory=Sensors)
    navigation: Navigation = field(default_factory=Navigation)
    physics: Physics = field(default_factory=Physics)
    grid: GridOptions = field(default_factory=GridOptions)

    @property
    def avoid_depth(self) -> float:
        """How far the flocking attractors' clarity looks (cells).

        ``navigation.depth``, but no farther than the distance sensors reach: they are what
        the attractors read.
        """
        return min(self.navigation.depth, self.sensors.proximity_range)

    def step_seconds(self, cell_size: float) -> float:
        """The time mapping: seconds of continuous time per source step."""
        phys = self.physics
        if phys.tick_seconds > 0:
            return phys.tick_seconds * phys.ticks_per_step
        return phys.step_cells * cell_size / phys.cruise_speed


def replace_fields(obj: Any, section: str, values: dict[str, Any]) -> Any:
    """``dataclasses.replace`` with unknown names as ConfigErrors; the dataclass checks values.

    ``values`` are typed (TOML, a design, a tuning space, code): strings are parsed only from
    ``--param`` text (:func:`epuck_swarm.runspec.params_from_text`), never here.
    """
    for name, value in values.items():
        field_kind(type(obj), section, name, value)
    try:
        return dataclasses.replace(obj, **values)
    except TypeError as e:
        raise ConfigError(section, values, str(e)) from None


def split_params(pairs: list[str], field: str = "--param") -> dict[str, dict[str, str]]:
    """Parse ``section.name=value`` strings into ``{section: {name: value}}``."""
    out: dict[str, dict[str, str]] = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        section, dot, name = key.strip().partition(".")
        if not sep or not dot or not section or not name:
            raise ConfigError(field, pair, "section.name=value, e.g. honey_bee.t_wait=300")
        out.setdefault(section, {})[name] = value.strip()
    return out


ENGINE_SECTIONS = ("body", "sensors", "navigation", "physics", "grid")
#: Parameter sections of the trial rather than the engine (``epuck_swarm.faults.Faults``).
TRIAL_SECTIONS = ("faults",)
#: Every section that applies to all algorithms alike (a design keeps it for each one).
SHARED_SECTIONS = ENGINE_SECTIONS + TRIAL_SECTIONS


def engine_with(params: dict[str, dict[str, Any]], engine: Engine | None = None) -> Engine:
    """An Engine with the engine sections of ``params`` applied."""
    engine = engine or Engine()
    changes = {}
    for section in ENGINE_SECTIONS:
        if section in params:
            values = params[section]
            base = getattr(engine, section)
            if section == "sensors" and "model" in values:  # a preset, then the overrides
                base = Sensors.preset(values["model"])
            changes[section] = replace_fields(base, section, values)
    return dataclasses.replace(engine, **changes)
