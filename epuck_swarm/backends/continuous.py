"""The continuous backend: a swarm of e-puck bodies in 2-D rigid-body physics.

The swarm is arrays, not a list of robots: poses, planned directions, wheel commands and
path integration of all robots live in arrays, and every per-tick or per-step job is one
compiled pass over them (numba). A step senses once (``sensing.py``: distance sensors,
camera, gripper and beacons over one shared neighbour index), builds the Perceptions the
controllers decide on, carries out grips, releases and broadcasts, and then runs
``physics.ticks_per_step`` ticks. Each tick the flocking attractors' plan (``steering.py``,
once per ``physics.replan_every`` ticks) becomes wheel speeds through the heading
controller and the brake (``drive.py``), handed to the bodies in one ``pymunk.batch`` write;
Chipmunk runs the tick's substeps (``bodies.py``, the only module that imports pymunk); one
batch read gives the new poses and the wheel odometry. Per-robot Python runs only where a
Perception is built for a controller.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections import defaultdict
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from .. import state
from ..config import Engine
from ..contract import (
    ITEM_KINDS,
    STOP,
    Action,
    Kind,
    Message,
    Perception,
)
from ..rules import LEDGER_ROWS, ItemLedger
from ..seeding import BACKEND, stream
from ..state import GENERATOR, N_ROBOTS, SIZE, Field
from ..swarm import Commands, Senses
from ..world import World
from . import drive, mechanics, sensing
from .bodies import Bodies
from .infrared import InfraredResponse
from .perceptions import PerceptionBuilder
from .rays import grip_cell
from .senses import RobotSenses, SwarmSenses
from .steering import Body as SteeringBody
from .steering import Steering
from .touchable import Touchable

_KIND_OF = tuple(Kind)  # Kind by value without the Enum call (hot loop)
_NO_GRIP = Kind.NOTHING
_new_tuple = tuple.__new__

_NO_NOISE = np.zeros((0, 0))


class ContinuousBackend:
    """A swarm of e-pucks in a pymunk world built from a World and a seed."""

    #: What a checkpoint saves (``epuck_swarm.state``): the robots' arrays, the lattice,
    #: the item ledger, the random stream and the bodies' exact state (``Bodies.snapshot``:
    #: each robot and wheel body's angle, position, velocity and turn rate, the items that
    #: have shapes, who holds a box or a gear), from which the pymunk space is rebuilt.
    #: The rest (sizes, steering, sensors, sinks, caches) derives from the configuration.
    CHECKPOINT_STATE = (
        Field("rng", GENERATOR),
        Field("items", "int8", (SIZE, SIZE), attr="grid_items"),
        Field("reachable", "bool", (SIZE, SIZE), attr="_touchable.reach"),
        Field("ledger", "int64", (len(LEDGER_ROWS), len(ITEM_KINDS))),
        Field("ticks", "int64"),
        Field("disabled", "bool", (N_ROBOTS,)),
        *(
            Field(name, dtype, (N_ROBOTS,), attr=f"_{name}")
            for dtype, names in (
                ("float64", ("goal", "speed", "target", "direction", "free")),
                ("bool", ("moving", "avoid", "reverse", "wheeled")),
            )
            for name in names
        ),
        Field("carried", "int64", (N_ROBOTS,), attr="_carried"),
        Field("wheel", "float64", (N_ROBOTS, 2), attr="_wheel"),
        Field("pose", "float64", (N_ROBOTS, 3), attr="_pose"),
        Field("odometry", "float64", (N_ROBOTS, 3), attr="_odo_prev"),
        Field("pi", "float64", (N_ROBOTS, 3)),
        Field("travelled", "float64", (N_ROBOTS,)),
        Field("step_start", "float64", (N_ROBOTS, 2), attr="_step_start"),
        Field("still_steps", "int64", (N_ROBOTS,), attr="_still_steps"),
        Field("backoff", "int64", (N_ROBOTS,), attr="_backoff"),
        Field("backoff_direction", "float64", (N_ROBOTS,), attr="_backoff_dir"),
        Field("body_robots", "float64", (N_ROBOTS, 6)),
        Field("body_controls", "float64", (N_ROBOTS, 6)),
        Field("body_items", "int64", ("shaped_items",)),
        Field("body_boxes", "bool", (N_ROBOTS,)),
        Field("body_geared", "bool", (N_ROBOTS,)),
    )
    #: The fields that are attributes (the rest: :meth:`checkpoint_state`).
    _ATTRIBUTES = tuple(
        f for f in CHECKPOINT_STATE if f.name != "ledger" and not f.name.startswith("body_")
    )

    def __init__(
        self,
        world: World,
        engine: Engine,
        n_robots: int,
        seed: int,
        senses: tuple[str, ...] = (),
    ):
        self.world = world
        self.engine = engine
        self.n_robots = n = n_robots
        body, phys, sens = engine.body, engine.physics, engine.sensors
        self.cell = world.cell_size
        self.size = world.size
        self.radius = body.radius / self.cell  # robot radius in cells
        self.half = phys.item_size / 2.0  # item half side in cells
        self.step_seconds = engine.step_seconds(self.cell)
        self.tick_seconds = (
            phys.tick_seconds if phys.tick_seconds > 0 else self.step_seconds / phys.ticks_per_step
        )
        max_travel = phys.cruise_speed * self.tick_seconds
        self.substeps = max(1, math.ceil(max_travel / (phys.substep_travel * body.radius)))
        self.rng = stream(seed, BACKEND)
        self.grid_items = np.array(world.items, dtype=np.int8)
        self._flat = self.grid_items.ravel()
        self.ledger = ItemLedger(
            {k: int(np.count_nonzero(self.grid_items == k)) for k in ITEM_KINDS}
        )
        self._touchable = Touchable(self.grid_items, world.start_cells)
        starts = world.start_cells
        chosen = self.rng.choice(len(starts), size=n, replace=False)
        heading = self.rng.uniform(-math.pi, math.pi, size=n)
        start = np.column_stack([starts[chosen] + 0.5, heading]).astype(np.float64)
        self.bodies = Bodies(
            self._touchable.items(self.grid_items), self.cell, self.half, body, phys, start
        )
        # The carried item rides carry_offset ahead of the centre; its outer corners are the
        # farthest point of a loaded robot, which must be clear for it to turn on the spot.
        self._carry_centre = phys.carry_offset
        front = self._carry_centre + self.half
        self._steering = Steering(
            dataclasses.replace(engine.navigation, depth=engine.avoid_depth),
            phys,
            SteeringBody(
                self.radius,
                self.half,
                front,
                max(self.radius, math.hypot(front, self.half)) + phys.turn_margin,
            ),
        )
        self._reach = max(
            sensing.index_reach(
                sens.proximity_range,
                sens.camera_range,
                engine.avoid_depth,
                self.radius,
                self.half,
                front,
            ),
            self._steering.reach(),
        )
        self._bearings = sens.bearings
        self._proximity = sensing.Rays.at(np.asarray(self._bearings))
        self._infrared = InfraredResponse(self.cell) if sens.response == "ir" else None
        self._camera = sensing.Rays.at(sensing.camera_bearings(sens.camera_rays, sens.camera_fov))
        self._sinks = [world.sink(k) for k in ITEM_KINDS]
        self._sink_rects = np.array([(s.x0, s.y0, s.x1, s.y1) for s in self._sinks], dtype=float)
        # What the controllers asked for, and this step's plan (steering.Plan).
        self._goal = np.zeros(n)  # world direction of the global attractor
        self._moving = np.zeros(n, dtype=np.bool_)
        self._avoid = np.ones(n, dtype=np.bool_)
        self._speed = np.ones(n)
        self._target = np.full(n, math.inf)  # distance to what it drives at (cells)
        self._direction = np.zeros(n)
        self._free = np.zeros(n)
        self._reverse = np.zeros(n, dtype=np.bool_)
        self._carried = np.zeros(n, dtype=np.int64)
        self._wheeled = np.zeros(n, dtype=np.bool_)  # driven by Action.wheels this step
        self._wheel = np.zeros((n, 2))  # their forward speed (m/s) and turn rate (rad/s)
        self._pending = mechanics.NO_BROADCASTS
        # The PI frame: origin at the start position, oriented by the compass.
        self._pose = np.zeros((n, 3))
        self._odo_prev = np.zeros((n, 3))
        self.pi = np.zeros((n, 3))
        self.travelled = np.zeros(n)
        #: Each wheel's measured rolling since the start (m): the wheel encoders.
        self.rolled = np.zeros((n, 2))
        #: The senses beyond the Perception's fields its controllers read (``senses.py``).
        self.senses = tuple(senses)
        self._motion = np.zeros((2, n, 3)) if "motion" in self.senses else None
        self._sync()
        self.pi[:, 2] = self._pose[:, 2]
        self._step_start = self._pose[:, :2].copy()
        self._still_steps = np.zeros(n, dtype=np.int64)
        self._backoff = np.zeros(n, dtype=np.int64)  # steps of back-off left
        self._backoff_dir = np.zeros(n)  # its world direction (rad)
        self._scene_cache: sensing.Scene | None = None
        self._build = PerceptionBuilder()
        #: Seconds spent per part (sensing, avoidance, physics), for ``epuck-swarm bench``.
        self.timing: dict[str, float] = defaultdict(float)
        self.ticks = 0
        #: Robots destroyed by :meth:`disable` (they stay in the arena as braked wrecks).
        self.disabled = np.zeros(n, dtype=bool)
        #: Called after every physics tick when set (the stress check watches each tick).
        self.after_tick: Callable[[], None] | None = None

    # --- observers' view ----------------------------------------------------------------

    def poses(self) -> np.ndarray:
        """``(n, 3)`` true x, y (cells) and heading (rad), as of the last tick."""
        return self._pose.copy()

    def carried(self) -> np.ndarray:
        """Kind value of each robot's carried item (0 for none)."""
        return self._carried.copy()

    def lattice(self) -> np.ndarray:
        """The live item lattice (read-only view)."""
        v = self.grid_items.view()
        v.setflags(write=False)
        return v

    def world_counts(self) -> dict[Kind, int]:
        """Items still on the lattice, counted from the lattice and checked against the shapes.

        Every static shape must sit on an item, and every item a robot can touch must have
        one.
        """
        counts = {k: int(np.count_nonzero(self.grid_items == int(k))) for k in ITEM_KINDS}
        shapes = self.bodies.items
        built = np.fromiter(shapes, dtype=np.int64, count=len(shapes))
        touchable = np.count_nonzero(self._touchable.items(self.grid_items))
        if (self._flat[built] == 0).any() or built.size != touchable:
            raise AssertionError("lattice and static shapes disagree")
        return counts

    def scene(self) -> sensing.Scene:
        """What the sensors see now: the lattice, the poses and every body's circle."""
        if self._scene_cache is None:
            self._scene_cache = sensing.Scene.of_swarm(
                self.grid_items,
                self.half,
                self._pose,
                self.radius,
                self._carried,
                self._carry_centre,
                self._reach,
            )
        return self._scene_cache

    # --- placing robots by hand ---------------------------------------------------------

    def place_robot(self, i: int, x: float, y: float, theta: float) -> None:
        """Put robot i at (x, y) cells with heading theta, at rest, odometry reset there.

        For tests, checks and the time-mapping benchmark, which set robots down by hand; the
        cell becomes reachable, so the items around it are in the physics.
        """
        self.bodies.place(i, x, y, theta)
        self._expose((int(math.floor(x)), int(math.floor(y))))
        self._sync()
        self.pi[i] = (0.0, 0.0, theta)

    def _sync(self) -> None:
        """Read every body afresh, with no odometry for the jump (after a hand placement)."""
        vals = self.bodies.read()
        drive.observe(
            vals,
            self.bodies.robot_rows,
            self.cell,
            self.engine.body.axle / 2.0,
            _NO_NOISE,
            self._pose,
            self._pose.copy(),
            np.zeros_like(self.pi),
            np.zeros_like(self.travelled),
            self.bodies.velocities(),
            np.zeros((self.n_robots, 2)),
        )
        self._odo_prev[...] = self._pose
        self._scene_cache = None

    def _expose(self, cell: tuple[int, int]) -> None:
        """``cell`` is reachable now: give the items it lets robots touch their shapes."""
        for x, y in self._touchable.open(cell, self.grid_items):
            self.bodies.add_item(x * self.size + y)

    # --- the step -------------------------------------------------------------------------

    def sense(self) -> list[Perception | None]:
        """Every robot's Perception (distance sensors, camera, gripper, beacons, PI)."""
        t0 = time.perf_counter()
        r, k, raw = self._readings()
        out = self._perceptions(r, k, raw, self._deliver())
        self.timing["sensing"] += time.perf_counter() - t0
        return out

    def sense_arrays(self) -> Senses:
        """Every robot's senses as arrays (the swarm path): what :meth:`sense` would give."""
        t0 = time.perf_counter()
        r, k, raw = self._readings()
        pose = self._pose
        start, m_bearing, m_distance, m_payload = mechanics.NO_MESSAGES
        if self._pending.senders.size:
            start, m_bearing, m_distance, m_payload = mechanics.deliver_arrays(
                self._pending,
                pose[:, 0],
                pose[:, 1],
                pose[:, 2],
                self.engine.sensors.comm_radius,
                self.disabled,
            )
        else:
            start = np.zeros(self.n_robots + 1, dtype=np.int64)
        self._pending = mechanics.NO_BROADCASTS
        out = Senses(
            proximity=k,
            proximity_kinds=r.proximity_kinds,
            proximity_raw=k if raw is None else raw,
            bearings=np.asarray(self._bearings, dtype=np.float64),
            cam_kind=r.camera_kind,
            cam_bearing=r.camera_bearing,
            cam_distance=r.camera_distance,
            cam_count=r.camera_count,
            loadable=r.grip,
            beacons=r.beacons,
            carrying=self._carried,
            position=self.pi[:, :2].copy(),
            heading=self.pi[:, 2].copy(),
            msg_start=start,
            msg_bearing=m_bearing,
            msg_distance=m_distance,
            msg_payload=m_payload,
            alive=~self.disabled,
        )
        self.timing["sensing"] += time.perf_counter() - t0
        return out

    def _readings(self) -> tuple[sensing.Readings, np.ndarray, np.ndarray | None]:
        """The compiled sensors' readings, k (with noise) and the raw units (or None)."""
        sens, phys = self.engine.sensors, self.engine.physics
        r = sensing.sense(
            self.scene(),
            self._proximity,
            sens.proximity_range,
            self._camera,
            sens.camera_range,
            sens.camera_occluder / 2.0,
            phys.gripper_reach,
            phys.gripper_half_angle,
            self._sink_rects,
            phys.sink_reach,
        )
        k, raw = r.proximity, None  # raw None: the linear sensors' own units are k
        if self._infrared is not None:
            raw, k = self._infrared.read(k, sens.proximity_range, self.rng)
        if sens.proximity_noise > 0:
            k = np.clip(k + self.rng.normal(0.0, sens.proximity_noise, size=k.shape), 0.0, 1.0)
        return r, k, raw

    def _swarm_senses(self) -> list[RobotSenses] | None:
        """Each robot's on-demand senses of this instant (``senses.py``), if declared."""
        if not self.senses:
            return None
        motion = self._motion
        swarm = SwarmSenses(
            self.scene(),
            self._pose.copy(),
            self._carried.copy(),
            self._sink_rects,
            tuple(int(k) for k in ITEM_KINDS),
            None if motion is None else motion[1].copy(),
            None if motion is None else motion[0].copy(),
            self.tick_seconds,
            self.rolled.copy(),
            self.ticks,
            self._clock,
            self.cell,
            self.engine.body.wheel_radius,
            self.engine.sensors.comm_radius,
            self.engine.physics.item_size,
        )
        return [RobotSenses(swarm, i) for i in range(self.n_robots)]

    def _clock(self) -> int:
        return self.ticks

    def _perceptions(
        self,
        r: sensing.Readings,
        k: np.ndarray,
        raw: np.ndarray | None,
        messages: list[tuple[Message, ...]],
    ) -> list[Perception | None]:
        """The readings as one Perception per robot (the only per-robot Python of a step)."""
        out = self._build.perceptions(
            r, k, raw, self._bearings, messages, self._carried, self.pi, self._swarm_senses()
        )
        return mechanics.mask_perceptions(out, self.disabled)

    def step(self, actions: Sequence[Action], ticks: int | None = None) -> None:
        """Grips, releases and broadcasts, then ``ticks_per_step`` ticks of motion.

        Args:
            actions: one per robot.
            ticks: how many ticks to run (a controller that decides every tick asks for
                one); None: ``physics.ticks_per_step``.
        """
        actions = mechanics.mask_actions(actions, self.disabled)
        pose = self._pose
        self._count_still(pose)
        if not actions:  # an empty swarm still lets time pass
            actions = [STOP] * self.n_robots
        heading, speed, avoid, grip, release, broadcast, target, wheels = zip(*actions, strict=True)
        self._grip_and_release(grip, release, pose)
        self._pending = mechanics.collect_broadcasts(actions, pose[:, 0], pose[:, 1])
        moving = np.fromiter((h is not None for h in heading), dtype=np.bool_, count=len(heading))
        if wheels.count(None) == len(wheels):
            self._wheeled[:] = False
        else:
            driven = [i for i, w in enumerate(wheels) if w is not None]
            lr = np.array([wheels[i] for i in driven], dtype=np.float64).reshape(-1, 2)
            self._set_wheels(np.array(driven, dtype=np.int64), lr, moving)
        self._moving = moving
        if moving.any():
            rows = np.flatnonzero(moving)
            h = np.fromiter((heading[i] for i in rows.tolist()), dtype=np.float64, count=rows.size)
            self._goal[rows] = pose[rows, 2] + h
            self._avoid[rows] = np.array(avoid, dtype=np.bool_)[rows]
            self._speed[rows] = np.clip(np.array(speed, dtype=np.float64)[rows], 0.0, 1.0)
            self._target[rows] = np.array(
                [math.inf if t is None else t for t in target], dtype=np.float64
            )[rows]
        self._run_ticks(ticks)

    def step_columns(self, cmd: Commands) -> None:
        """:meth:`step` for actions as columns (the swarm path; ``epuck_swarm.swarm``)."""
        d = self.disabled
        heading, grip, release = cmd.heading, cmd.grip, cmd.release
        broadcast, wheeled = cmd.broadcast, cmd.wheeled
        if d.any():  # a wreck neither moves, grips, releases nor broadcasts
            heading = np.where(d, np.nan, heading)
            grip = np.where(d, 0, grip)
            release = release & ~d
            broadcast = broadcast & ~d
            wheeled = wheeled & ~d
        pose = self._pose
        self._count_still(pose)
        self._grip_and_release(grip.tolist(), release.tolist(), pose)
        if broadcast.any():
            senders = np.flatnonzero(broadcast)
            self._pending = mechanics.Broadcasts(
                senders, pose[senders, 0], pose[senders, 1], cmd.payload[senders]
            )
        else:
            self._pending = mechanics.NO_BROADCASTS
        moving = ~np.isnan(heading)
        if wheeled.any():
            rows = np.flatnonzero(wheeled)
            self._set_wheels(rows, cmd.wheels[rows], moving)
        else:
            self._wheeled[:] = False
        self._moving = moving
        if moving.any():
            rows = np.flatnonzero(moving)
            self._goal[rows] = pose[rows, 2] + heading[rows]
            self._avoid[rows] = cmd.avoid[rows]
            self._speed[rows] = np.clip(cmd.speed[rows], 0.0, 1.0)
            self._target[rows] = cmd.target[rows]
        self._run_ticks()

    def _run_ticks(self, ticks: int | None = None) -> None:
        """The back-off, then ``ticks`` ticks (None: ``physics.ticks_per_step``)."""
        self._back_off()
        every = self.engine.physics.replan_every
        for k in range(self.engine.physics.ticks_per_step if ticks is None else ticks):
            self._tick(replan=k % every == 0)

    def _set_wheels(self, rows: np.ndarray, lr: np.ndarray, moving: np.ndarray) -> None:
        """The robots ``rows`` set their wheel speeds ``lr`` (rad/s); they plan no heading."""
        self._wheeled[:] = False
        body = self.engine.body
        self._wheel[rows] = drive.wheel_motion(
            lr[:, 0], lr[:, 1], body.wheel_radius, body.axle / 2.0, body.max_wheel_speed
        )
        self._wheeled[rows] = True
        moving[rows] = False

    def _count_still(self, pose: np.ndarray) -> None:
        """Count, per robot, the steps in a row it drove (avoiding) but stayed put."""
        driving = self._moving & self._avoid
        if driving.any():
            start = self._step_start
            moved = np.hypot(pose[:, 0] - start[:, 0], pose[:, 1] - start[:, 1])
            still = driving & (moved < self.engine.navigation.still_distance)
            self._still_steps = np.where(still, self._still_steps + 1, 0)
        else:
            self._still_steps = np.zeros(self.n_robots, dtype=np.int64)
        self._step_start = pose[:, :2].copy()

    def _back_off(self) -> None:
        """Send robots stuck in a crowd the way with the most room for a few steps.

        ``navigation.backoff_after`` steps of driving without moving start
        ``navigation.backoff_steps`` steps towards :meth:`Steering.way_out`, in place of the
        controller's heading (the controller is not told; its PI sees the motion).
        """
        nav = self.engine.navigation
        if not nav.backoff_after or not nav.backoff_steps:
            return
        active = self._moving & self._avoid
        start = active & (self._still_steps >= nav.backoff_after) & (self._backoff == 0)
        if start.any():
            rows = np.flatnonzero(start)
            self._backoff_dir[rows] = self._steering.way_out(self.scene(), rows)
            self._backoff[rows] = nav.backoff_steps
            self._still_steps[rows] = 0
        on = active & (self._backoff > 0)
        self._goal[on] = self._backoff_dir[on]
        self._backoff = np.maximum(self._backoff - 1, 0)

    def _grip_and_release(self, grip: Sequence, release: Sequence, pose: np.ndarray) -> None:
        phys = self.engine.physics
        if grip.count(_NO_GRIP) != len(grip):
            reach = self.radius + phys.gripper_reach
            for i, k in enumerate(grip):  # robot order: a conflict goes to the lower id
                if k == _NO_GRIP or self._carried[i]:
                    continue
                cell = grip_cell(
                    self._flat,
                    self.size,
                    pose[i, 0],
                    pose[i, 1],
                    pose[i, 2],
                    int(k),
                    reach,
                    phys.gripper_half_angle,
                )
                if cell >= 0:
                    self._pick(i, cell, Kind(k))
        if any(release):
            for i, rel in enumerate(release):
                if rel and self._carried[i]:
                    kind = _KIND_OF[self._carried[i]]
                    sink = self.world.sink(kind)
                    p = pose[i]
                    gx = max(sink.x0 - p[0], 0.0, p[0] - sink.x1)
                    gy = max(sink.y0 - p[1], 0.0, p[1] - sink.y1)
                    here = kind if math.hypot(gx, gy) <= phys.sink_reach else None
                    if self.ledger.try_release(kind, here):
                        self._drop(i)

    def _pick(self, i: int, cell: int, kind: Kind) -> None:
        self.bodies.remove_item(cell)
        self._flat[cell] = 0
        self._expose(divmod(cell, self.size))
        self.ledger.pick(kind)
        self.bodies.attach_box(i, self._carry_centre)
        self._carried[i] = int(kind)
        self._scene_cache = None

    def _drop(self, i: int) -> None:
        self.bodies.detach_box(i)
        self._carried[i] = 0
        self._scene_cache = None

    def _deliver(self) -> list[tuple[Message, ...]]:
        """Last step's broadcasts, heard where each was sent (``mechanics.deliver``)."""
        pose = self._pose
        out = mechanics.deliver(
            self._pending,
            pose[:, 0],
            pose[:, 1],
            pose[:, 2],
            self.engine.sensors.comm_radius,
            self.disabled,
        )
        self._pending = mechanics.NO_BROADCASTS
        return out

    def _tick(self, replan: bool) -> None:
        eng = self.engine
        body, phys = eng.body, eng.physics
        t0 = time.perf_counter()
        if replan and not self._moving.any():  # the plan of a swarm at rest (attractors.plan)
            self._direction, self._free = self._goal.copy(), np.zeros(self.n_robots)
            self._reverse = np.zeros(self.n_robots, dtype=np.bool_)
        elif replan:
            plan = self._steering.plan(
                self.scene(),
                self._goal,
                self._moving,
                self._avoid,
                self._target,
                self._carried,
                self._reverse,
            )
            self._direction, self._free, self._reverse = plan.direction, plan.free, plan.reverse
        bodies = self.bodies
        drive.command(
            self._pose,
            self._direction,
            self._free,
            self._reverse,
            self._moving,
            self._speed,
            self._wheeled,
            self._wheel,
            bodies.geared,
            bodies.robot_rows,
            bodies.control_rows,
            self.cell,
            phys.cruise_speed,
            phys.brake_horizon,
            body.axle / 2.0,
            body.max_wheel_speed,
            phys.turn_gain,
            self.tick_seconds,
            bodies.velocities(),
        )
        t1 = time.perf_counter()
        self.timing["avoidance"] += t1 - t0
        bodies.write()
        bodies.step(self.tick_seconds / self.substeps, self.substeps)
        vals = bodies.read()
        sigma = phys.odometry_noise
        noise = self.rng.normal(0.0, sigma, size=(2, self.n_robots)) if sigma > 0 else _NO_NOISE
        drive.observe(
            vals,
            bodies.robot_rows,
            self.cell,
            body.axle / 2.0,
            noise,
            self._pose,
            self._odo_prev,
            self.pi,
            self.travelled,
            bodies.velocities(),
            self.rolled,
        )
        if self._motion is not None:  # the motion sense: the robots' velocity, and before
            self._motion[0] = self._motion[1]
            self._motion[1] = bodies.velocities()[bodies.robot_rows]
        self._scene_cache = None
        self.timing["physics"] += time.perf_counter() - t1
        self.ticks += 1
        if self.after_tick is not None:
            self.after_tick()

    # --- checkpoints --------------------------------------------------------------------

    @property
    def outbox(self) -> mechanics.Broadcasts:
        """The broadcasts of the last step, to be heard in the next (a checkpoint saves them)."""
        return self._pending

    @outbox.setter
    def outbox(self, sent: mechanics.Broadcasts) -> None:
        self._pending = sent

    def checkpoint_state(self) -> dict[str, Any]:
        """The declared state now (``CHECKPOINT_STATE``)."""
        snap = self.bodies.snapshot()
        return {
            **state.read(self, self._ATTRIBUTES),
            "ledger": self.ledger.counts(),
            **{f"body_{k}": v for k, v in snap.items()},
        }

    def restore_state(self, saved: dict[str, Any]) -> None:
        """Lay saved state over this fresh backend and rebuild its pymunk space from it."""
        state.write(self, self._ATTRIBUTES, saved)
        self.ledger.set_counts(saved["ledger"])
        self._flat = self.grid_items.ravel()
        snap = {k: saved[f"body_{k}"] for k in ("robots", "controls", "items", "boxes", "geared")}
        self.bodies = Bodies.rebuilt(
            snap,
            self.size,
            self.cell,
            self.half,
            self.engine.body,
            self.engine.physics,
            self._carry_centre,
        )
        self.bodies.read()
        self._scene_cache = None

    # --- faults -------------------------------------------------------------------------

    def disable(self, ids: Sequence[int]) -> None:
        """Destroy robots: from now on they get no Perception and their actions are ignored.

        A destroyed e-puck stays where it stopped as a physical obstacle (its body is not
        removed: indices, body rows and the other robots' sensing stay as they were), braked
        by its wheel joint, so other robots can push it only as hard as their motors allow.
        A carried item is put back on the lattice, on the free cell nearest where it was
        held that no robot or carried item overlaps (``ItemLedger.lose_carried``); if no
        such cell lies within 3 cells, the wreck keeps it (still counted as carried).

        Args:
            ids: robot indices; already destroyed ones are ignored.
        """
        for i in sorted({int(i) for i in ids}):
            if self.disabled[i]:
                continue
            self.disabled[i] = True
            self._moving[i] = False
            kind = int(self._carried[i])
            if not kind:
                continue
            pose = self._pose
            d = self._carry_centre
            held = (pose[i, 0] + d * math.cos(pose[i, 2]), pose[i, 1] + d * math.sin(pose[i, 2]))
            self._drop(i)
            cell = self._free_cell_near(held, self.scene())
            if cell is None:  # nowhere to put it: the wreck keeps holding it
                self.bodies.attach_box(i, self._carry_centre)
                self._carried[i] = kind
                self._scene_cache = None
                continue
            self._restore_item(cell, Kind(kind))
            self.ledger.lose_carried(Kind(kind))

    def _free_cell_near(
        self, point: tuple[float, float], scene: sensing.Scene, reach: int = 3
    ) -> int | None:
        """The lattice cell (flat index) nearest ``point`` where an item fits, or None.

        No body may overlap it: carried boxes are squares, whose corners reach sqrt 2 times
        their inscribed circle (``mechanics.put_down_cell``'s tie rule).
        """
        circles = scene.circles
        grow = np.where(np.arange(len(circles)) < self.n_robots, 1.0, math.sqrt(2.0))
        cell = mechanics.put_down_cell(
            point,
            self.grid_items,
            self._sinks,
            reach=reach,
            occupied=mechanics.bodies_block(circles[:, :2], circles[:, 2] * grow + 0.01, self.half),
        )
        return None if cell is None else cell[0] * self.size + cell[1]

    def _restore_item(self, cell: int, kind: Kind) -> None:
        """Put an item of ``kind`` back on the lattice at ``cell`` (static shape included)."""
        x, y = divmod(cell, self.size)
        self.grid_items[x, y] = int(kind)
        if self._touchable.touches(x, y):
            self.bodies.add_item(cell)
        self._scene_cache = None
