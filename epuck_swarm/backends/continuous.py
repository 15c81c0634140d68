"""The continuous backend: e-puck bodies in pymunk (the only module that imports pymunk).

Robots are dynamic discs driven like a differential-drive robot: each tick the flocking
attractors pick a direction, a heading controller turns it into wheel speeds within the
wheel limit, and one ``pymunk.batch`` write sets them as the velocities of the robots'
kinematic control bodies, each tied to its robot by a pivot and a gear joint of bounded
force (pymunk's tank example), so that contacts win over the motors and a robot pushing an
obstacle stalls instead of sinking into it (setting the robots' own velocities before
``step`` lets them sink in; a ``velocity_func`` per body would cost about 9 us each;
facts/pymunk.md).
Items are static squares on the lattice; a gripped item leaves the static index and rides
in front of its robot as part of its body. Only the items a robot can touch are in the
space (:class:`~.touchable.Touchable`): in a dense world most items are walled in by
others, and building a shape for each of them set the set-up time and half the memory.
Sensing runs over all robots at once (``sensing.py``, its ray loops compiled in
``kernels.py``), so a tick's cost does not grow with the number of items.
"""

from __future__ import annotations

import math
import time
from collections import defaultdict
from collections.abc import Callable, Sequence

import numpy as np
import pymunk
import pymunk.batch

from ..config import Engine
from ..contract import (
    ITEM_KINDS,
    PROXIMITY_BEARINGS,
    STOP,
    Action,
    Beacon,
    Detection,
    Kind,
    Message,
    Perception,
    new_perception,
)
from ..rules import ItemLedger
from ..seeding import BACKEND, stream
from ..world import World
from . import drive, sensing
from .steering import Body as SteeringBody
from .steering import Steering
from .touchable import Touchable

_ROBOT_CAT = 0b001
_ITEM_CAT = 0b010
_WALL_CAT = 0b100

#: Slack for a distance exactly on a range limit (cells), as the grid's ``EDGE_EPS``.
_EDGE_EPS = 1e-9

_KIND_OF = tuple(Kind)  # Kind by value without the Enum call (hot loop)

_LOADABLE = {
    (False, False): frozenset(),
    (True, False): frozenset({Kind.P}),
    (False, True): frozenset({Kind.NP}),
    (True, True): frozenset({Kind.P, Kind.NP}),
}


def static_space(
    items: np.ndarray, cell: float, half: float, phys
) -> tuple[pymunk.Space, dict[int, pymunk.Shape]]:
    """A space with the arena's walls and an item square on every occupied lattice cell.

    Returns:
        The space and its item shapes by flat cell index ``x * size + y``.
    """
    space = pymunk.Space()
    space.iterations = phys.solver_iterations
    space.collision_slop = phys.collision_slop
    space.damping = 1.0
    size = items.shape[0]
    side = size * cell
    wall_filter = pymunk.ShapeFilter(categories=_WALL_CAT)
    thick = cell  # walls are one cell thick, outside the arena
    for a, b in (
        ((-thick, -thick), (side + thick, 0)),
        ((-thick, side), (side + thick, side + thick)),
        ((-thick, 0), (0, side)),
        ((side, 0), (side + thick, side)),
    ):
        wall = pymunk.Poly(
            space.static_body, [(a[0], a[1]), (b[0], a[1]), (b[0], b[1]), (a[0], b[1])]
        )
        wall.filter = wall_filter
        wall.friction = 0.0
        space.add(wall)
    item_shapes: dict[int, pymunk.Shape] = {}
    xs, ys = np.nonzero(items)
    shapes = []
    for x, y in zip(xs.tolist(), ys.tolist(), strict=True):
        s = item_shape(space, x, y, cell, half)
        item_shapes[x * size + y] = s
        shapes.append(s)
    if shapes:
        space.add(*shapes)
    return space, item_shapes


def item_shape(space: pymunk.Space, x: int, y: int, cell: float, half: float) -> pymunk.Poly:
    """The static square of the item on lattice cell (x, y), not yet added to ``space``."""
    cx, cy, h = (x + 0.5) * cell, (y + 0.5) * cell, half * cell
    s = pymunk.Poly(
        space.static_body, [(cx - h, cy - h), (cx + h, cy - h), (cx + h, cy + h), (cx - h, cy + h)]
    )
    s.filter = pymunk.ShapeFilter(categories=_ITEM_CAT)
    s.friction = 0.0
    return s


class ContinuousBackend:
    """A swarm of e-pucks in a pymunk world built from a World and a seed."""

    def __init__(self, world: World, engine: Engine, n_robots: int, seed: int):
        self.world = world
        self.engine = engine
        self.n_robots = n_robots
        body, phys = engine.body, engine.physics
        self.cell = world.cell_size
        self.size = world.size
        self.radius = body.radius / self.cell  # robot radius in cells
        self.half = phys.item_size / 2.0  # item half side in cells
        self.step_seconds = engine.step_seconds(self.cell)
        self.tick_seconds = self.step_seconds / phys.ticks_per_step
        max_travel = phys.cruise_speed * self.tick_seconds
        self.substeps = max(1, math.ceil(max_travel / (phys.substep_travel * body.radius)))
        self.rng = stream(seed, BACKEND)
        self.grid_items = np.array(world.items, dtype=np.int8)
        self.ledger = ItemLedger(
            {k: int(np.count_nonzero(self.grid_items == k)) for k in ITEM_KINDS}
        )
        self._build_space()
        self._place_robots()
        self._goal = np.zeros(n_robots)  # world direction of the global attractor
        self._moving = np.zeros(n_robots, dtype=bool)
        self._avoid = np.ones(n_robots, dtype=bool)
        self._speed = np.ones(n_robots)
        self._reverse = np.zeros(n_robots, dtype=bool)
        self._target = np.full(n_robots, math.inf)  # distance to what it drives at (cells)
        # Set by every replan (_replan): direction, room and drive sense (steering.Plan).
        self._direction: np.ndarray
        self._free: np.ndarray
        # The carried item rides carry_offset ahead of the centre; its outer corners are the
        # farthest point of a loaded robot, which must be clear for it to turn on the spot.
        self._carry_centre = phys.carry_offset
        front = self._carry_centre + self.half
        self._steering = Steering(
            engine.navigation,
            phys,
            SteeringBody(
                self.radius,
                self.half,
                front,
                max(self.radius, math.hypot(front, self.half)) + phys.turn_margin,
            ),
        )
        self._pending: list[tuple[float, float, int, object]] = []
        self._sinks = [world.sink(k) for k in ITEM_KINDS]
        #: Seconds spent per part (sensing, avoidance, physics), for ``epuck-swarm bench``.
        self.timing: dict[str, float] = defaultdict(float)
        self.ticks = 0
        #: Robots destroyed by :meth:`disable` (they stay in the arena as braked wrecks).
        self.disabled = np.zeros(n_robots, dtype=bool)
        #: Called after every physics tick when set (the stress check watches each tick).
        self.after_tick: Callable[[], None] | None = None

    # --- construction -------------------------------------------------------------------

    def _build_space(self) -> None:
        self._touchable = Touchable(self.grid_items, self.world.start_cells)
        self.space, self._item_shapes = static_space(
            self._touchable.items(self.grid_items), self.cell, self.half, self.engine.physics
        )

    def _expose(self, cell: tuple[int, int]) -> None:
        """``cell`` is reachable now: give the items it lets robots touch their shapes."""
        for x, y in self._touchable.open(cell, self.grid_items):
            flat = x * self.size + y
            if flat not in self._item_shapes:
                s = item_shape(self.space, x, y, self.cell, self.half)
                self.space.add(s)
                self._item_shapes[flat] = s

    def teleport(self, i: int, x: float, y: float, theta: float) -> None:
        """Put robot i at (x, y) cells with heading theta, at rest, odometry reset there.

        For tests and the time-mapping benchmark, which set robots down by hand; the cell
        becomes reachable, so the items around it are in the physics.
        """
        b = self.bodies[i]
        b.position = (x * self.cell, y * self.cell)
        b.angle = theta
        b.velocity = (0, 0)
        b.angular_velocity = 0
        self.space.reindex_shapes_for_body(b)
        self._expose((int(math.floor(x)), int(math.floor(y))))
        self._odo_prev = self.poses().copy()
        self.pi[i] = (0.0, 0.0, theta)

    def _place_robots(self) -> None:
        body_cfg, phys = self.engine.body, self.engine.physics
        starts = self.world.start_cells
        chosen = self.rng.choice(len(starts), size=self.n_robots, replace=False)
        heading = self.rng.uniform(-math.pi, math.pi, size=self.n_robots)
        self.bodies: list[pymunk.Body] = []
        robot_filter = pymunk.ShapeFilter(categories=_ROBOT_CAT)
        r = body_cfg.radius
        controls = []
        for k, th in zip(chosen.tolist(), heading.tolist(), strict=True):
            b = pymunk.Body(body_cfg.mass, pymunk.moment_for_circle(body_cfg.mass, 0, r))
            b.position = ((starts[k][0] + 0.5) * self.cell, (starts[k][1] + 0.5) * self.cell)
            b.angle = th
            shape = pymunk.Circle(b, r)
            shape.filter = robot_filter
            shape.friction = 0.0
            # The wheels: a kinematic control body whose velocity is the commanded one, tied to
            # the robot by velocity-only joints of bounded force (pymunk's tank example), so
            # contacts win over the motors and a pushing robot stalls instead of sinking in.
            control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            control.position = b.position
            pivot = pymunk.PivotJoint(control, b, (0, 0), (0, 0))
            pivot.max_bias = 0.0
            pivot.max_force = phys.drive_force
            gear = pymunk.GearJoint(control, b, 0.0, 1.0)
            gear.max_bias = 0.0
            gear.max_force = phys.drive_torque
            self.space.add(b, shape, control, pivot, gear)
            self.bodies.append(b)
            controls.append(control)
        self._robot_ids = np.array([b.id for b in self.bodies], dtype=np.int64)
        self._control_ids = np.array([c.id for c in controls], dtype=np.int64)
        self._row_ids: np.ndarray | None = None
        self._carried = np.zeros(self.n_robots, dtype=np.int64)
        self._carried_shape: list[pymunk.Shape | None] = [None] * self.n_robots
        self._buf = pymunk.batch.Buffer()
        self._set_buf = pymunk.batch.Buffer()
        self._vel: np.ndarray | None = None  # the velocities _set_buf exports
        pose = self.poses()
        self._odo_prev = pose.copy()
        self._step_start = pose[:, :2].copy()
        self._still_steps = np.zeros(self.n_robots, dtype=np.int64)
        self._backoff = np.zeros(self.n_robots, dtype=np.int64)  # steps of back-off left
        self._backoff_dir = np.zeros(self.n_robots)  # its world direction (rad)
        # The PI frame: origin at the start position, oriented by the compass.
        self.pi = np.zeros((self.n_robots, 3))
        self.pi[:, 2] = pose[:, 2]
        self.travelled = np.zeros(self.n_robots)

    # --- observers' view ----------------------------------------------------------------

    _FIELDS = (
        pymunk.batch.BodyFields.BODY_ID
        | pymunk.batch.BodyFields.ANGLE
        | pymunk.batch.BodyFields.POSITION
        | pymunk.batch.BodyFields.VELOCITY
        | pymunk.batch.BodyFields.ANGULAR_VELOCITY
    )

    def _read(self) -> np.ndarray:
        """All bodies' [angle, x, y, vx, vy, w] rows (SI), with the robot/control row maps."""
        self._buf.clear()
        pymunk.batch.get_space_bodies(self.space, self._FIELDS, self._buf)
        ids = np.frombuffer(self._buf.int_buf(), dtype=np.int64)
        vals = np.frombuffer(self._buf.float_buf(), dtype=np.float64).reshape(-1, 6).copy()
        if self._row_ids is None or not np.array_equal(ids, self._row_ids):
            # Rows follow Chipmunk's own order, not ours: map them through the body ids.
            order = np.argsort(ids)
            self._robot_rows = order[np.searchsorted(ids, self._robot_ids, sorter=order)]
            self._control_rows = order[np.searchsorted(ids, self._control_ids, sorter=order)]
            self._row_ids = ids.copy()
        return vals

    def poses(self) -> np.ndarray:
        """``(n, 3)`` true x, y (cells) and heading (rad)."""
        vals = self._read()[self._robot_rows]
        return np.column_stack([vals[:, 1] / self.cell, vals[:, 2] / self.cell, vals[:, 0]])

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
        counts = {k: int(np.count_nonzero(self.grid_items == k)) for k in ITEM_KINDS}
        flat = self.grid_items.ravel()
        built = np.fromiter(self._item_shapes, dtype=np.int64, count=len(self._item_shapes))
        touchable = np.count_nonzero(self._touchable.items(self.grid_items))
        if (flat[built] == 0).any() or built.size != touchable:
            raise AssertionError("lattice and static shapes disagree")
        return counts

    # --- the step -------------------------------------------------------------------------

    def _scene(self, pose: np.ndarray) -> sensing.Scene:
        n = self.n_robots
        circles = [np.column_stack([pose[:, 0], pose[:, 1], np.full(n, self.radius)])]
        owners = [np.arange(n)]
        carrying = np.flatnonzero(self._carried)
        if carrying.size:
            d = self._carry_centre
            th = pose[carrying, 2]
            circles.append(
                np.column_stack(
                    [
                        pose[carrying, 0] + d * np.cos(th),
                        pose[carrying, 1] + d * np.sin(th),
                        np.full(carrying.size, self.half),
                    ]
                )
            )
            owners.append(carrying)
        return sensing.Scene(
            self.grid_items,
            self.half,
            pose[:, 0],
            pose[:, 1],
            pose[:, 2],
            self.radius,
            np.concatenate(circles),
            np.concatenate(owners),
        )

    def sense(self) -> list[Perception | None]:
        """Every robot's Perception (distance sensors, camera, gripper, beacons, PI)."""
        t0 = time.perf_counter()
        sens = self.engine.sensors
        pose = self.poses()
        scene = self._scene(pose)
        k, kinds = sensing.proximity(scene, np.asarray(PROXIMITY_BEARINGS), sens.proximity_range)
        if sens.proximity_noise > 0:
            k = np.clip(k + self.rng.normal(0.0, sens.proximity_noise, size=k.shape), 0.0, 1.0)
        cam = sensing.camera(
            scene, sens.camera_rays, sens.camera_fov, sens.camera_range, sens.camera_occluder / 2.0
        )
        _, gkinds, _ = sensing.grippable(
            scene, self.engine.physics.gripper_reach, self.engine.physics.gripper_half_angle
        )
        has_p = (gkinds == Kind.P).any(axis=1).tolist()
        has_np = (gkinds == Kind.NP).any(axis=1).tolist()
        beacons = [self._beacons(pose, s) for s in self._sinks]
        kinds_t = [tuple(_KIND_OF[v] for v in row) for row in kinds.tolist()]
        k_t = [tuple(row) for row in k.tolist()]
        pi = self.pi.tolist()
        carried = self._carried.tolist()
        messages = self._deliver(pose)
        out: list[Perception | None] = []
        for i in range(self.n_robots):
            out.append(
                new_perception(
                    proximity=k_t[i],
                    proximity_kinds=kinds_t[i],
                    camera=tuple(Detection(_KIND_OF[kd], b, d) for kd, b, d in cam[i]),
                    loadable=_LOADABLE[(has_p[i], has_np[i])],
                    sink_p=beacons[0][i],
                    sink_np=beacons[1][i],
                    carrying=_KIND_OF[carried[i]],
                    position=(pi[i][0], pi[i][1]),
                    heading=pi[i][2],
                    messages=tuple(messages[i]),
                )
            )
        self.timing["sensing"] += time.perf_counter() - t0
        return self._without_disabled(out)

    def _beacons(self, pose: np.ndarray, sink) -> list[Beacon]:
        cx, cy = sink.centre
        dx, dy = cx - pose[:, 0], cy - pose[:, 1]
        dist = np.hypot(dx, dy)
        bearing = (np.arctan2(dy, dx) - pose[:, 2] + math.pi) % (2 * math.pi) - math.pi
        # Distance from the robot's centre to the sink's rectangle of cells.
        gx = np.maximum(np.maximum(sink.x0 - pose[:, 0], 0.0), pose[:, 0] - sink.x1)
        gy = np.maximum(np.maximum(sink.y0 - pose[:, 1], 0.0), pose[:, 1] - sink.y1)
        at = (np.hypot(gx, gy) <= self.engine.physics.sink_reach).tolist()
        return [
            Beacon(b, d, a) for b, d, a in zip(bearing.tolist(), dist.tolist(), at, strict=True)
        ]

    def step(self, actions: Sequence[Action]) -> None:
        """Grips, releases and broadcasts, then ``ticks_per_step`` ticks of motion."""
        actions = self._active_actions(actions)
        pose = self.poses()
        self._count_still(pose)
        self._grip_and_release(actions, pose)
        self._broadcast(actions, pose)
        for i, a in enumerate(actions):
            moving = a.heading is not None
            self._moving[i] = moving
            if moving:
                self._goal[i] = pose[i, 2] + a.heading
                self._avoid[i] = a.avoid
                self._speed[i] = min(max(a.speed, 0.0), 1.0)
                self._target[i] = math.inf if a.target is None else a.target
        self._back_off(pose)
        every = self.engine.physics.replan_every
        for k in range(self.engine.physics.ticks_per_step):
            self._tick(replan=k % every == 0)

    def _count_still(self, pose: np.ndarray) -> None:
        """Count, per robot, the steps in a row it drove (avoiding) but stayed put."""
        moved = np.hypot(pose[:, 0] - self._step_start[:, 0], pose[:, 1] - self._step_start[:, 1])
        still = self._moving & self._avoid & (moved < self.engine.navigation.still_distance)
        self._still_steps = np.where(still, self._still_steps + 1, 0)
        self._step_start = pose[:, :2].copy()

    def _back_off(self, pose: np.ndarray) -> None:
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
            self._backoff_dir[rows] = self._steering.way_out(self._scene(pose), rows)
            self._backoff[rows] = nav.backoff_steps
            self._still_steps[rows] = 0
        on = active & (self._backoff > 0)
        self._goal[on] = self._backoff_dir[on]
        self._backoff = np.maximum(self._backoff - 1, 0)

    def _grip_and_release(self, actions: Sequence[Action], pose: np.ndarray) -> None:
        want = [i for i, a in enumerate(actions) if a.grip != Kind.NOTHING and not self._carried[i]]
        if want:
            scene = self._scene(pose)
            cells, kinds, dist = sensing.grippable(
                scene, self.engine.physics.gripper_reach, self.engine.physics.gripper_half_angle
            )
            for i in want:  # robot order: a conflict goes to the lower id, deterministically
                k = actions[i].grip
                d = np.where(
                    (kinds[i] == k) & (self.grid_items.ravel()[np.maximum(cells[i], 0)] == k),
                    dist[i],
                    np.inf,
                )
                j = int(np.argmin(d))
                if np.isfinite(d[j]):
                    self._pick(i, int(cells[i, j]), Kind(k))
        for i, a in enumerate(actions):
            if a.release and self._carried[i]:
                kind = Kind(int(self._carried[i]))
                sink = self.world.sink(kind)
                g = self._sink_gap(pose[i], sink)
                here = kind if g <= self.engine.physics.sink_reach else None
                if self.ledger.try_release(kind, here):
                    self._drop(i)

    @staticmethod
    def _sink_gap(p: np.ndarray, sink) -> float:
        gx = max(sink.x0 - p[0], 0.0, p[0] - sink.x1)
        gy = max(sink.y0 - p[1], 0.0, p[1] - sink.y1)
        return math.hypot(gx, gy)

    def _pick(self, i: int, cell: int, kind: Kind) -> None:
        self.space.remove(self._item_shapes.pop(cell))
        self.grid_items.ravel()[cell] = 0
        self._expose(divmod(cell, self.size))
        self.ledger.pick(kind)
        c = self.cell
        h = self.half * c
        front = self._carry_centre * c
        body = self.bodies[i]
        box = pymunk.Poly(body, [(front - h, -h), (front + h, -h), (front + h, h), (front - h, h)])
        box.filter = pymunk.ShapeFilter(categories=_ROBOT_CAT)
        box.friction = 0.0
        self.space.add(box)
        self._carried_shape[i] = box
        self._carried[i] = int(kind)

    def _drop(self, i: int) -> None:
        shape = self._carried_shape[i]
        if shape is not None:
            self.space.remove(shape)
        self._carried_shape[i] = None
        self._carried[i] = 0

    def _broadcast(self, actions: Sequence[Action], pose: np.ndarray) -> None:
        """Remember this step's broadcasts with where each sender stood when it sent them.

        They are heard at the next ``sense``, where the range and bearing are measured from
        each receiver's pose at that moment, so a receiver that moved in between still gets
        the sender's position right (a payload that gives a place relative to its sender
        gives it from there).
        """
        self._pending = [
            (pose[i, 0], pose[i, 1], i, a.broadcast)
            for i, a in enumerate(actions)
            if a.broadcast is not None
        ]

    def _deliver(self, pose: np.ndarray) -> list[list[Message]]:
        inbox: list[list[Message]] = [[] for _ in range(self.n_robots)]
        # inclusive, as on the grid: a receiver exactly at the radius hears (the distance
        # of two bodies placed 5 cells apart comes out of metres a rounding error above 5)
        radius = self.engine.sensors.comm_radius + _EDGE_EPS
        for sx, sy, s, payload in self._pending:
            dx = sx - pose[:, 0]
            dy = sy - pose[:, 1]
            dist = np.hypot(dx, dy)
            bearing = (np.arctan2(dy, dx) - pose[:, 2] + math.pi) % (2 * math.pi) - math.pi
            for r in np.flatnonzero(dist <= radius).tolist():
                if r != s:
                    inbox[r].append(Message(payload, float(bearing[r]), float(dist[r])))
        self._pending = []
        return inbox

    def _tick(self, replan: bool) -> None:
        eng = self.engine
        body, phys = eng.body, eng.physics
        t0 = time.perf_counter()
        pose = self.poses()
        if replan:
            self._replan(pose)
        else:
            moved = np.hypot(pose[:, 0] - self._odo_prev[:, 0], pose[:, 1] - self._odo_prev[:, 1])
            self._free = np.maximum(self._free - moved, 0.0)
        speed = phys.cruise_speed * self._speed
        speed = np.minimum(speed, self._free * self.cell / phys.brake_horizon)
        # The side that leads: the front, or the back of a robot backing out of a tight spot.
        err = drive.wrap(self._direction - pose[:, 2] - math.pi * self._reverse)
        v, w = drive.wheel_command(
            err, speed, self._reverse, body.axle / 2.0, body.max_wheel_speed, phys.turn_gain
        )
        v = np.where(self._moving, v, 0.0)
        w = np.where(self._moving, w, 0.0)
        t1 = time.perf_counter()
        self.timing["avoidance"] += t1 - t0
        dt = self.tick_seconds / self.substeps
        # One velocity for the whole tick, along the chord of the arc the wheels would drive
        # (the heading half a tick ahead): exact for constant curvature, and one batch write
        # per tick instead of one per substep.
        self._drive(v, w, pose[:, 2] + w * self.tick_seconds / 2.0)
        for _ in range(self.substeps):
            self.space.step(dt)
        self._odometry(self.poses())
        self.timing["physics"] += time.perf_counter() - t1
        self.ticks += 1
        if self.after_tick is not None:
            self.after_tick()

    def _replan(self, pose: np.ndarray) -> None:
        """This step's direction, room and drive sense of every robot (``steering.py``)."""
        plan = self._steering.plan(
            self._scene(pose), self._goal, self._moving, self._avoid, self._target, self._carried
        )
        self._direction, self._free, self._reverse = plan.direction, plan.free, plan.reverse

    def _drive(self, v: np.ndarray, w: np.ndarray, th: np.ndarray) -> None:
        """Set every control body's velocity: speed v along direction th, turn rate w."""
        vals = self._read()
        rows = self._control_rows
        vals[rows, 3] = v * np.cos(th)
        vals[rows, 4] = v * np.sin(th)
        vals[rows, 5] = w
        vel = self._vel
        if vel is None or vel.shape[0] != vals.shape[0]:
            # One buffer for the run, written in place each tick, instead of a new Buffer
            # (two C arrays allocated) per tick; the body count never changes in a run.
            vel = self._vel = np.ascontiguousarray(vals[:, 3:6])
            self._set_buf.set_float_buf(vel)
        else:
            vel[...] = vals[:, 3:6]
        pymunk.batch.set_space_bodies(
            self.space,
            pymunk.batch.BodyFields.VELOCITY | pymunk.batch.BodyFields.ANGULAR_VELOCITY,
            self._set_buf,
        )

    def _odometry(self, pose: np.ndarray) -> None:
        """Path integration from wheel odometry: the wheels measure rolling, not sliding."""
        prev = self._odo_prev
        dth = (pose[:, 2] - prev[:, 2] + math.pi) % (2 * math.pi) - math.pi
        mid = prev[:, 2] + dth / 2.0
        dx = (pose[:, 0] - prev[:, 0]) * self.cell
        dy = (pose[:, 1] - prev[:, 1]) * self.cell
        forward = dx * np.cos(mid) + dy * np.sin(mid)  # metres along the body axis
        half_axle = self.engine.body.axle / 2.0
        left = forward - dth * half_axle
        right = forward + dth * half_axle
        sigma = self.engine.physics.odometry_noise
        if sigma > 0:
            left = left * (1.0 + self.rng.normal(0.0, sigma, size=left.shape))
            right = right * (1.0 + self.rng.normal(0.0, sigma, size=right.shape))
        fwd = (left + right) / 2.0 / self.cell
        turn = (right - left) / (2.0 * half_axle)
        h = self.pi[:, 2] + turn / 2.0
        self.pi[:, 0] += fwd * np.cos(h)
        self.pi[:, 1] += fwd * np.sin(h)
        self.pi[:, 2] = (self.pi[:, 2] + turn + math.pi) % (2 * math.pi) - math.pi
        self.travelled += np.hypot(dx, dy) / self.cell
        self._odo_prev = pose

    # --- checks for tests and the benchmarks ---------------------------------------------

    def floor_seconds(self, steps: int = 200) -> float:
        """Seconds of one raw pymunk step of this scene: Chipmunk's own minimum per tick.

        A new space with the same walls and items, and one free disc per robot where the
        robot is now, moving at cruise speed along its heading: no joints, no sensing, no
        substeps, one ``space.step`` of a tick. ``epuck-swarm bench`` divides a tick's
        cost by it (``floor_ratio``).
        """
        space, _ = static_space(self.grid_items, self.cell, self.half, self.engine.physics)
        body_cfg, phys = self.engine.body, self.engine.physics
        robot_filter = pymunk.ShapeFilter(categories=_ROBOT_CAT)
        for x, y, th in self.poses().tolist():
            b = pymunk.Body(
                body_cfg.mass, pymunk.moment_for_circle(body_cfg.mass, 0, body_cfg.radius)
            )
            b.position = (x * self.cell, y * self.cell)
            b.velocity = (phys.cruise_speed * math.cos(th), phys.cruise_speed * math.sin(th))
            shape = pymunk.Circle(b, body_cfg.radius)
            shape.filter = robot_filter
            shape.friction = 0.0
            space.add(b, shape)
        space.step(self.tick_seconds)  # warm the broad phase
        t0 = time.perf_counter()
        for _ in range(steps):
            space.step(self.tick_seconds)
        return (time.perf_counter() - t0) / steps

    def penetration(self) -> float:
        """The deepest overlap of a robot body with an item, a wall or a robot (radius fraction)."""
        pose = self.poses()
        r = self.radius
        x, y = pose[:, 0], pose[:, 1]
        worst = np.maximum.reduce(
            [r - x, r - y, x + r - self.size, y + r - self.size, np.zeros_like(x)]
        )
        # Items: the distance from each robot's centre to the squares in its 5 x 5 window.
        cells, _, _ = sensing.grippable(self._scene(pose), reach=1.5, half_angle=math.pi)
        has = cells >= 0
        cx = np.where(has, cells // self.size, 0) + 0.5
        cy = np.where(has, cells % self.size, 0) + 0.5
        gx = np.maximum(np.abs(x[:, None] - cx) - self.half, 0.0)
        gy = np.maximum(np.abs(y[:, None] - cy) - self.half, 0.0)
        into_items = np.where(has, r - np.hypot(gx, gy), 0.0).max(axis=1, initial=0.0)
        worst = np.maximum(worst, into_items)
        if self.n_robots > 1:
            from .raycast import neighbour_pairs

            a, b = neighbour_pairs(pose[:, :2], 2 * r)
            if a.size:
                d = np.hypot(x[a] - x[b], y[a] - y[b])
                np.maximum.at(worst, a, 2 * r - d)
        return float(worst.max() / r) if self.n_robots else 0.0

    # --- faults -------------------------------------------------------------------------

    def disable(self, ids: Sequence[int]) -> None:
        """Destroy robots: from now on they get no Perception and their actions are ignored.

        A destroyed e-puck stays where it stopped as a physical obstacle (its body is not
        removed: indices, body rows and the other robots' sensing stay as they were), braked
        by its wheel joints, so other robots can push it only as hard as their motors allow.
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
            pose = self.poses()
            d = self._carry_centre
            held = (pose[i, 0] + d * math.cos(pose[i, 2]), pose[i, 1] + d * math.sin(pose[i, 2]))
            shape = self._carried_shape[i]
            self._drop(i)
            cell = self._free_cell_near(held, pose)
            if cell is None:  # nowhere to put it: the wreck keeps holding it
                assert shape is not None  # a robot that carries an item holds its box
                self._carried_shape[i] = shape
                self._carried[i] = kind
                self.space.add(shape)
                continue
            self._restore_item(cell, Kind(kind))
            self.ledger.lose_carried(Kind(kind))

    def _free_cell_near(
        self, point: tuple[float, float], pose: np.ndarray, reach: int = 3
    ) -> int | None:
        """The lattice cell (flat index) nearest ``point`` where an item fits, or None."""
        scene = self._scene(pose)
        circles = scene.circles
        # Carried boxes are squares: their corners reach sqrt 2 times their inscribed circle.
        grow = np.where(np.arange(len(circles)) < self.n_robots, 1.0, math.sqrt(2.0))
        reach_r = circles[:, 2] * grow + 0.01
        px, py = int(math.floor(point[0])), int(math.floor(point[1]))
        sink_cells = {
            (x, y) for s in self._sinks for x in range(s.x0, s.x1) for y in range(s.y0, s.y1)
        }
        best, best_d = None, math.inf
        for x in range(px - reach, px + reach + 1):
            for y in range(py - reach, py + reach + 1):
                if (
                    not (0 <= x < self.size and 0 <= y < self.size)
                    or self.grid_items[x, y]
                    or (x, y) in sink_cells
                ):
                    continue
                cx, cy = x + 0.5, y + 0.5
                gx = np.maximum(np.abs(circles[:, 0] - cx) - self.half, 0.0)
                gy = np.maximum(np.abs(circles[:, 1] - cy) - self.half, 0.0)
                if (np.hypot(gx, gy) < reach_r).any():
                    continue
                dist = math.hypot(cx - point[0], cy - point[1])
                if dist < best_d:
                    best, best_d = x * self.size + y, dist
        return best

    def _restore_item(self, cell: int, kind: Kind) -> None:
        """Put an item of ``kind`` back on the lattice at ``cell`` (static shape included)."""
        x, y = divmod(cell, self.size)
        self.grid_items[x, y] = int(kind)
        if self._touchable.touches(x, y):
            s = item_shape(self.space, x, y, self.cell, self.half)
            self.space.add(s)
            self._item_shapes[cell] = s

    def _without_disabled(self, perceptions: list[Perception | None]) -> list[Perception | None]:
        """``sense``'s list with None for destroyed robots (indices stay robot ids)."""
        if not self.disabled.any():
            return perceptions
        return [None if d else p for p, d in zip(perceptions, self.disabled.tolist(), strict=True)]

    def _active_actions(self, actions: Sequence[Action]) -> Sequence[Action]:
        """``step``'s actions with every destroyed robot's replaced by a stop."""
        if not self.disabled.any():
            return actions
        return [STOP if d else a for a, d in zip(actions, self.disabled.tolist(), strict=True)]
