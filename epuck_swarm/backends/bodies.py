"""The continuous e-pucks' bodies in pymunk: the only module that imports pymunk.

Robots are dynamic discs driven like a differential-drive robot. The wheels are a kinematic
control body per robot, tied to it by a pivot joint of bounded force (pymunk's tank
example): the control body's velocity is the commanded one, and because the joint is solved
together with the contacts, a contact wins over the motor and a robot pushing an obstacle
stalls instead of sinking into it (setting the robots' own velocities before a step lets
them sink in; facts/pymunk.md). Contacts have no friction, so a bare disc feels no torque
and is turned by setting its angular velocity; a loaded robot's item does feel torques, so
it turns through a gear joint of bounded torque (``physics.gear_joints``).
Items are static squares on the lattice; a gripped item leaves the static index and rides
in front of its robot as part of its body. Only the items a robot can touch are in the
space (:class:`~.touchable.Touchable`).

Chipmunk makes a contact only once two shapes overlap, so a first contact overshoots by up
to one substep's relative travel. Every shape is grown by ``physics.contact_margin`` and
the allowed overlap (``collision_slop``) by twice that: contacts start that much before the
true bodies touch, and push back only once they overlap, so fewer substeps keep the same
overlap bound.

All state crosses to and from the rest of the backend through :class:`Bodies`: one
``pymunk.batch`` read of every body after a tick, one write of every velocity before it.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pymunk
import pymunk.batch

from ..config import Body, Physics

_ROBOT_CAT = 0b001
_ITEM_CAT = 0b010
_WALL_CAT = 0b100

_STATE = (
    pymunk.batch.BodyFields.ANGLE
    | pymunk.batch.BodyFields.POSITION
    | pymunk.batch.BodyFields.VELOCITY
    | pymunk.batch.BodyFields.ANGULAR_VELOCITY
)
_VELOCITIES = pymunk.batch.BodyFields.VELOCITY | pymunk.batch.BodyFields.ANGULAR_VELOCITY


def new_space(phys: Physics, margin: float) -> pymunk.Space:
    """An empty space with the solver settings of ``phys`` (``margin`` in metres)."""
    space = pymunk.Space()
    space.iterations = phys.solver_iterations
    space.collision_slop = phys.collision_slop + 2.0 * margin
    space.collision_bias = phys.collision_bias
    space.damping = 1.0
    return space


def add_walls(space: pymunk.Space, side: float, thick: float, margin: float) -> None:
    """The arena's walls, ``thick`` metres thick outside ``[0, side]^2`` (metres)."""
    wall_filter = pymunk.ShapeFilter(categories=_WALL_CAT)
    for a, b in (
        ((-thick, -thick), (side + thick, 0)),
        ((-thick, side), (side + thick, side + thick)),
        ((-thick, 0), (0, side)),
        ((side, 0), (side + thick, side)),
    ):
        wall = pymunk.Poly(
            space.static_body,
            [(a[0], a[1]), (b[0], a[1]), (b[0], b[1]), (a[0], b[1])],
            radius=margin,
        )
        wall.filter = wall_filter
        wall.friction = 0.0
        space.add(wall)


def item_shape(
    space: pymunk.Space, x: int, y: int, cell: float, half: float, margin: float
) -> pymunk.Poly:
    """The static square of the item on lattice cell (x, y), not yet added to ``space``."""
    cx, cy, h = (x + 0.5) * cell, (y + 0.5) * cell, half * cell
    s = pymunk.Poly(
        space.static_body,
        [(cx - h, cy - h), (cx + h, cy - h), (cx + h, cy + h), (cx - h, cy + h)],
        radius=margin,
    )
    s.filter = pymunk.ShapeFilter(categories=_ITEM_CAT)
    s.friction = 0.0
    return s


class Bodies:
    """The pymunk space of one continuous trial: walls, touchable items and the robots.

    Args:
        items: ``(size, size)`` the item kinds that get a static shape (touchable ones).
        cell: metres per cell.
        half: an item's half side (cells).
        body: the e-puck's body.
        phys: the physics settings.
        starts: ``(n, 3)`` each robot's x, y (cells) and heading (rad).

    Attributes:
        space: the pymunk space.
        substep_seconds: seconds spent in ``space.step`` so far,
        substeps_done: and how many steps were taken (the bench's physics floor per tick).
    """

    def __init__(
        self,
        items: np.ndarray,
        cell: float,
        half: float,
        body: Body,
        phys: Physics,
        starts: np.ndarray,
    ):
        self.cell = cell
        self.half = half
        self.body = body
        self.phys = phys
        self.margin = phys.contact_margin * body.radius
        self.space = new_space(phys, self.margin)
        add_walls(self.space, items.shape[0] * cell, cell, self.margin)
        self.size = items.shape[0]
        self.items: dict[int, pymunk.Shape] = {}
        xs, ys = np.nonzero(items)
        shapes = []
        for x, y in zip(xs.tolist(), ys.tolist(), strict=True):
            s = item_shape(self.space, x, y, cell, half, self.margin)
            self.items[x * self.size + y] = s
            shapes.append(s)
        if shapes:
            self.space.add(*shapes)
        self._robot_filter = pymunk.ShapeFilter(categories=_ROBOT_CAT)
        self.robots: list[pymunk.Body] = []
        self.controls: list[pymunk.Body] = []
        n = starts.shape[0]
        self._gears: list[pymunk.GearJoint | None] = [None] * n
        self._boxes: list[pymunk.Shape | None] = [None] * n
        #: Which robots turn through a gear joint now.
        self.geared = np.zeros(n, dtype=np.bool_)
        r = body.radius
        for i, (x, y, th) in enumerate(starts.tolist()):
            b = pymunk.Body(body.mass, pymunk.moment_for_circle(body.mass, 0, r))
            b.position = (x * cell, y * cell)
            b.angle = th
            shape = pymunk.Circle(b, r + self.margin)
            shape.filter = self._robot_filter
            shape.friction = 0.0
            control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            control.position = b.position
            pivot = pymunk.PivotJoint(control, b, (0, 0), (0, 0))
            pivot.max_bias = 0.0
            pivot.max_force = phys.drive_force
            self.space.add(b, shape, control, pivot)
            self.robots.append(b)
            self.controls.append(control)
            if phys.gear_joints == "all":
                self._gear(i, True)
        self._robot_ids = np.array([b.id for b in self.robots], dtype=np.int64)
        self._control_ids = np.array([c.id for c in self.controls], dtype=np.int64)
        self._row_ids = np.zeros(0, dtype=np.int64)
        self.robot_rows = np.zeros(n, dtype=np.int64)
        self.control_rows = np.zeros(n, dtype=np.int64)
        self._read_buf = pymunk.batch.Buffer()
        self._write_buf = pymunk.batch.Buffer()
        self._vel = np.zeros((0, 3))
        self.substep_seconds = 0.0
        self.substeps_done = 0

    # --- the batch I/O ----------------------------------------------------------------

    def read(self) -> np.ndarray:
        """Every body's [angle, x, y, vx, vy, w] (SI) in batch order, from one batch read.

        The rows follow Chipmunk's own order, not ours: :attr:`robot_rows` and
        :attr:`control_rows` map robots to them. That order changes only when bodies come
        or go (none do in a run), so the ids are read again only when the count changes.
        The array is valid until the next read.
        """
        buf = self._read_buf
        buf.clear()
        pymunk.batch.get_space_bodies(self.space, _STATE, buf)
        vals = np.frombuffer(buf.float_buf(), dtype=np.float64).reshape(-1, 6)
        if vals.shape[0] != self._row_ids.shape[0]:
            self._map_rows()
        return vals

    def _map_rows(self) -> None:
        """Where each robot's and each control body's row is in a batch read."""
        buf = pymunk.batch.Buffer()
        pymunk.batch.get_space_bodies(self.space, pymunk.batch.BodyFields.BODY_ID, buf)
        ids = np.frombuffer(buf.int_buf(), dtype=np.int64).copy()
        order = np.argsort(ids)
        self.robot_rows = order[np.searchsorted(ids, self._robot_ids, sorter=order)]
        self.control_rows = order[np.searchsorted(ids, self._control_ids, sorter=order)]
        self._row_ids = ids

    def velocities(self) -> np.ndarray:
        """The ``(bodies, 3)`` velocity rows that :meth:`write` hands to every body.

        One array for the run, exported once to the write buffer and changed in place
        (the body count never changes in a run).
        """
        rows = self._row_ids.shape[0]
        if self._vel.shape[0] != rows:
            self._vel = np.zeros((rows, 3))
            self._write_buf.set_float_buf(self._vel)
        return self._vel

    def write(self) -> None:
        """Set every body's velocity and turn rate from :meth:`velocities`."""
        pymunk.batch.set_space_bodies(self.space, _VELOCITIES, self._write_buf)

    def step(self, dt: float, substeps: int) -> None:
        """``substeps`` physics steps of ``dt`` seconds, timed."""
        step = self.space.step
        t0 = time.perf_counter()
        for _ in range(substeps):
            step(dt)
        self.substep_seconds += time.perf_counter() - t0
        self.substeps_done += substeps

    # --- checkpoints -----------------------------------------------------------------

    def snapshot(self) -> dict[str, np.ndarray]:
        """Everything :meth:`rebuilt` needs to make this space again.

        Each robot's and wheel body's angle, position, velocity and turn rate (SI), the
        items that have shapes, and who holds a box or a gear.

        Chipmunk's contacts and its joints' accumulated impulses are not in it: pymunk
        cannot set them, so a rebuilt space starts them afresh (``epuck_swarm.checkpoint``).
        """

        def rows(bodies: list[pymunk.Body]) -> np.ndarray:
            return np.array(
                [(b.angle, *b.position, *b.velocity, b.angular_velocity) for b in bodies],
                dtype=np.float64,
            ).reshape(-1, 6)

        return {
            "robots": rows(self.robots),
            "controls": rows(self.controls),
            "items": np.array(sorted(self.items), dtype=np.int64),
            "boxes": np.array([b is not None for b in self._boxes], dtype=np.bool_),
            "geared": self.geared.copy(),
        }

    @classmethod
    def rebuilt(
        cls,
        snap: dict[str, np.ndarray],
        size: int,
        cell: float,
        half: float,
        body: Body,
        phys: Physics,
        box_front: float,
    ) -> Bodies:
        """A new space holding the bodies of :meth:`snapshot`, each in its exact state."""
        items = np.zeros((size, size), dtype=np.bool_)
        items.flat[snap["items"]] = True
        robots, controls = snap["robots"], snap["controls"]
        starts = np.column_stack([robots[:, 1] / cell, robots[:, 2] / cell, robots[:, 0]])
        out = cls(items, cell, half, body, phys, starts)
        for i in np.flatnonzero(snap["boxes"]).tolist():
            out.attach_box(i, box_front)
        for i in np.flatnonzero(snap["geared"] & ~out.geared).tolist():
            out._gear(i, True)
        for group, values in ((out.robots, robots), (out.controls, controls)):
            for b, (angle, x, y, vx, vy, w) in zip(group, values.tolist(), strict=True):
                b.angle = angle
                b.position = (x, y)
                b.velocity = (vx, vy)
                b.angular_velocity = w
        for b in out.robots:
            out.space.reindex_shapes_for_body(b)
        return out

    # --- changes ---------------------------------------------------------------------

    def place(self, i: int, x: float, y: float, theta: float) -> None:
        """Put robot i at (x, y) cells with heading theta, at rest."""
        for b in (self.robots[i], self.controls[i]):
            b.position = (x * self.cell, y * self.cell)
            b.angle = theta
            b.velocity = (0, 0)
            b.angular_velocity = 0
        self.space.reindex_shapes_for_body(self.robots[i])

    def add_item(self, cell: int) -> None:
        """Give the item on flat lattice cell ``cell`` its static shape (once)."""
        if cell not in self.items:
            x, y = divmod(cell, self.size)
            s = item_shape(self.space, x, y, self.cell, self.half, self.margin)
            self.space.add(s)
            self.items[cell] = s

    def remove_item(self, cell: int) -> None:
        """Take the static shape of the item on ``cell`` out of the space."""
        self.space.remove(self.items.pop(cell))

    def attach_box(self, i: int, front: float) -> None:
        """Robot i holds an item, its centre ``front`` cells ahead of the robot's."""
        c = self.cell
        h = self.half * c
        f = front * c
        box = pymunk.Poly(
            self.robots[i], [(f - h, -h), (f + h, -h), (f + h, h), (f - h, h)], radius=self.margin
        )
        box.filter = self._robot_filter
        box.friction = 0.0
        self.space.add(box)
        self._boxes[i] = box
        if self.phys.gear_joints == "loaded":
            self._gear(i, True)

    def detach_box(self, i: int) -> None:
        """Robot i no longer holds an item."""
        box = self._boxes[i]
        if box is not None:
            self.space.remove(box)
        self._boxes[i] = None
        if self.phys.gear_joints == "loaded":
            self._gear(i, False)

    def _gear(self, i: int, on: bool) -> None:
        gear = self._gears[i]
        if on and gear is None:
            gear = pymunk.GearJoint(self.controls[i], self.robots[i], 0.0, 1.0)
            gear.max_bias = 0.0
            gear.max_force = self.phys.drive_torque
            # The wheels turn from the body's own rate: no jerk when the gear engages.
            self.controls[i].angular_velocity = self.robots[i].angular_velocity
            self.space.add(gear)
            self._gears[i] = gear
        elif not on and gear is not None:
            self.space.remove(gear)
            self._gears[i] = None
        self.geared[i] = on


def floor_step_seconds(
    items: np.ndarray,
    cell: float,
    half: float,
    body: Body,
    phys: Physics,
    poses: np.ndarray,
    dt: float,
    steps: int,
) -> float:
    """Seconds of one raw pymunk step of a scene: Chipmunk's own minimum per tick.

    A new space with the same walls and items, and one free disc per robot at ``poses``
    (cells), moving at cruise speed along its heading: no joints, no margin, no sensing,
    one ``space.step`` of ``dt``.
    """
    space = new_space(phys, 0.0)
    add_walls(space, items.shape[0] * cell, cell, 0.0)
    xs, ys = np.nonzero(items)
    space.add(
        *[
            item_shape(space, x, y, cell, half, 0.0)
            for x, y in zip(xs.tolist(), ys.tolist(), strict=True)
        ]
    )
    robot_filter = pymunk.ShapeFilter(categories=_ROBOT_CAT)
    for x, y, th in poses.tolist():
        b = pymunk.Body(body.mass, pymunk.moment_for_circle(body.mass, 0, body.radius))
        b.position = (x * cell, y * cell)
        b.velocity = (phys.cruise_speed * math.cos(th), phys.cruise_speed * math.sin(th))
        shape = pymunk.Circle(b, body.radius)
        shape.filter = robot_filter
        shape.friction = 0.0
        space.add(b, shape)
    space.step(dt)  # warm the broad phase
    t0 = time.perf_counter()
    for _ in range(steps):
        space.step(dt)
    return (time.perf_counter() - t0) / steps
