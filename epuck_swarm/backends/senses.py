"""Senses beyond the Perception's fields, measured on demand at the instant of a Perception.

Some controllers need to see more than the contract's snapshot carries: a camera image
column by column, a long forward range, the floor under the body, the body's motion, the
wheels' turns (the Webots e-puck's devices: docs/webots.md). A controller declares the ones
it reads (``ControllerSpec.senses``), and its Perceptions carry a :class:`RobotSenses`: a
handle on the scene of that same instant, which measures a sense only when the controller
asks for it, so that a camera nobody enables costs nothing. A handle is valid until the
world moves on (the backend's next tick); reading it later is an error, not a stale value.

Lengths are in cells and angles in radians from the robot's heading, as everywhere in the
contract; the motion is in SI units (m/s², rad/s) in the robot's frame (x forward, y left).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from .kernels import INF, circle_one, inverse, march_inv, wall_inv
from .rays import _NOTHING, _ROBOT, _WALL

if TYPE_CHECKING:
    from .scene import Scene

#: Every sense a controller may declare:
#:
#: - ``camera_image``: what rays at given bearings meet first (kind, distance), and how far
#:   the walls lie along them: a rendered camera's columns (:meth:`RobotSenses.rays`);
#: - ``range``: the same for a single forward ray, a time-of-flight sensor;
#: - ``floor``: which sink, if any, lies under given points of the body or along rays
#:   (:meth:`RobotSenses.floor`, :meth:`RobotSenses.floor_along`);
#: - ``motion``: the body's acceleration and turn rate (:meth:`RobotSenses.motion`);
#: - ``wheels``: how far each wheel has rolled since the start (:meth:`RobotSenses.wheels`).
SENSES = ("camera_image", "range", "floor", "motion", "wheels")


@njit(cache=True, nogil=True)
def _cast(
    flat, size, half, x, y, th, bearings, reach, cx, cy, cr, owner, carried, i, kind, t, wall
):  # pragma: no cover
    """First hits of robot ``i``'s rays: ``kind``, distance ``t`` (inf: none), walls."""
    n = carried.shape[0]
    for q in range(bearings.shape[0]):
        a = th + bearings[q]
        u = math.cos(a)
        v = math.sin(a)
        iu, iv = inverse(u), inverse(v)
        t_wall = wall_inv(x, y, u, v, iu, iv, size, 0.0)
        wall[q] = t_wall
        best = t_wall if t_wall <= reach else INF
        k = _WALL if best < INF else _NOTHING
        t_item, cell = march_inv(flat, size, x, y, u, v, iu, iv, min(reach, t_wall), half)
        if t_item < best:
            best = t_item
            k = int(flat[cell])
        for c in range(cx.shape[0]):
            if owner[c] == i:
                continue
            d = circle_one(cx[c] - x, cy[c] - y, cr[c], u, v)
            if d < best and d <= reach:
                best = d
                k = _ROBOT if c < n else int(carried[owner[c]])
        kind[q] = k
        t[q] = best


@njit(cache=True, nogil=True)
def _floor(x, y, th, bearings, distances, sinks, out):  # pragma: no cover
    """The sink (1-based row of ``sinks``, 0 none) at each distance along each bearing.

    ``distances`` is ``(len(bearings), k)``: its own distances for each bearing.
    """
    for q in range(bearings.shape[0]):
        u = math.cos(th + bearings[q])
        v = math.sin(th + bearings[q])
        for r in range(distances.shape[1]):
            px = x + distances[q, r] * u
            py = y + distances[q, r] * v
            out[q, r] = 0
            for s in range(sinks.shape[0]):
                if sinks[s, 0] <= px < sinks[s, 2] and sinks[s, 1] <= py < sinks[s, 3]:
                    out[q, r] = s + 1
                    break


class SwarmSenses:
    """The senses of every robot at one instant (the backend makes one per ``sense``).

    Args:
        scene: what the rays meet (the lattice, every body).
        pose: ``(n, 3)`` true poses (cells, rad), copied.
        carried: ``(n,)`` each robot's carried Kind value, copied.
        sinks: ``(s, 4)`` each sink's x0, y0, x1, y1 (cells) and ``sink_kinds`` their Kinds.
        sink_kinds: the Kind value of each sink row.
        velocity: ``(n, 3)`` vx, vy (m/s) and turn rate (rad/s) now,
        previous: and one tick earlier (None: the motion sense is not kept).
        tick_seconds: one tick (s).
        rolled: ``(n, 2)`` each wheel's rolling since the start (m), copied.
        stamp: the backend tick this instant belongs to; ``clock()`` tells the current one.
        clock: returns the backend's current tick.
        cell: metres per cell.
        wheel_radius: the wheels' radius (m).
        radio_range: how far a broadcast is heard (cells; ``sensors.comm_radius``).
        item_size: an item's side (cells; ``physics.item_size``).
    """

    def __init__(
        self,
        scene: Scene,
        pose: np.ndarray,
        carried: np.ndarray,
        sinks: np.ndarray,
        sink_kinds: tuple[int, ...],
        velocity: np.ndarray | None,
        previous: np.ndarray | None,
        tick_seconds: float,
        rolled: np.ndarray,
        stamp: int,
        clock,
        cell: float,
        wheel_radius: float,
        radio_range: float,
        item_size: float,
    ):
        self.scene = scene
        self.pose = pose
        self.carried = np.ascontiguousarray(carried, dtype=np.int64)
        self.sinks = np.ascontiguousarray(sinks, dtype=np.float64)
        self.sink_kinds = sink_kinds
        self.velocity = velocity
        self.previous = previous
        self.tick_seconds = tick_seconds
        self.rolled = rolled
        self.stamp = stamp
        self._clock = clock
        self.cell = cell
        self.wheel_radius = wheel_radius
        self.radio_range = radio_range
        self.item_size = item_size

    def robot(self, i: int) -> RobotSenses:
        """Robot ``i``'s handle."""
        return RobotSenses(self, i)

    def check(self) -> None:
        """Refuse a read after the world has moved on from this instant."""
        if self._clock() != self.stamp:
            raise RuntimeError(
                "Perception.senses read after the world moved on: measure a sense during "
                "the step whose Perception carries it"
            )


class RobotSenses:
    """One robot's senses at the instant of its Perception (see the module docstring)."""

    __slots__ = ("_swarm", "i")

    def __init__(self, swarm: SwarmSenses, i: int):
        self._swarm = swarm
        self.i = i

    @property
    def cell(self) -> float:
        """Metres per cell, for senses read in SI units."""
        return self._swarm.cell

    @property
    def wheel_radius(self) -> float:
        """The wheels' radius (m), for the wheels sense as angles."""
        return self._swarm.wheel_radius

    @property
    def radio_range(self) -> float:
        """How far this robot's broadcasts are heard (cells)."""
        return self._swarm.radio_range

    @property
    def item_size(self) -> float:
        """An item's side (cells)."""
        return self._swarm.item_size

    def rays(self, bearings: np.ndarray, reach: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What rays from the robot's centre at ``bearings`` meet first within ``reach``.

        Items are their true squares (``physics.item_size``), bodies their circles (a
        carried item is seen as its kind), and the robot's own body and item are not
        seen. The ``camera_image`` and ``range`` senses.

        Returns:
            ``(kind, t, wall)`` per ray: the Kind value met first (``WALL`` for the
            arena's wall, ``NOTHING`` when nothing lies within reach), its distance from
            the centre (cells; inf for nothing), and the distance to the wall along the
            ray whatever lies before it.
        """
        sw = self._swarm
        sw.check()
        sc = sw.scene
        b = np.ascontiguousarray(bearings, dtype=np.float64)
        kind = np.empty(b.shape[0], dtype=np.int64)
        t = np.empty(b.shape[0])
        wall = np.empty(b.shape[0])
        p = sw.pose[self.i]
        _cast(
            sc.flat,
            sc.size,
            sc.half,
            float(p[0]),
            float(p[1]),
            float(p[2]),
            b,
            float(reach),
            sc.cx,
            sc.cy,
            sc.cr,
            sc.owner,
            sw.carried,
            self.i,
            kind,
            t,
            wall,
        )
        return kind, t, wall

    def floor(self, points: np.ndarray) -> list[int]:
        """The Kind of the sink under each point, 0 for bare floor (the ``floor`` sense).

        Args:
            points: ``(k, 2)`` points in the robot's frame (cells; x forward, y left).
        """
        sw = self._swarm
        sw.check()
        x, y, th = (float(v) for v in sw.pose[self.i])
        c, s = math.cos(th), math.sin(th)
        out = []
        for fx, fy in np.asarray(points, dtype=np.float64).reshape(-1, 2).tolist():
            px, py = x + fx * c - fy * s, y + fx * s + fy * c
            kind = 0
            for (x0, y0, x1, y1), k in zip(sw.sinks.tolist(), sw.sink_kinds, strict=True):
                if x0 <= px < x1 and y0 <= py < y1:
                    kind = k
                    break
            out.append(kind)
        return out

    def floor_along(self, bearings: np.ndarray, distances: np.ndarray) -> np.ndarray:
        """The Kind of the sink at each distance along each bearing, 0 for bare floor.

        Args:
            bearings: ``(q,)`` directions from the heading (rad).
            distances: ``(q, k)`` distances from the centre along each (cells), or ``(k,)``
                the same for every bearing.

        Returns:
            ``(q, k)`` Kind values.
        """
        sw = self._swarm
        sw.check()
        b = np.ascontiguousarray(np.atleast_1d(bearings), dtype=np.float64)
        d = np.asarray(distances, dtype=np.float64)
        d = np.ascontiguousarray(np.broadcast_to(d, (b.shape[0], d.shape[-1])))
        rows = np.empty(d.shape, dtype=np.int64)
        p = sw.pose[self.i]
        _floor(float(p[0]), float(p[1]), float(p[2]), b, d, sw.sinks, rows)
        kinds = np.array((0, *sw.sink_kinds), dtype=np.int64)
        return kinds[rows]

    def motion(self) -> tuple[float, float, float]:
        """The body's acceleration over the last tick (m/s², x forward, y left) and turn rate.

        The ``motion`` sense: an accelerometer's and a gyro's horizontal reading, gravity
        left out.
        """
        sw = self._swarm
        sw.check()
        if sw.velocity is None or sw.previous is None:
            raise RuntimeError("the motion sense was not declared (ControllerSpec.senses)")
        v, p = sw.velocity[self.i], sw.previous[self.i]
        ax = (v[0] - p[0]) / sw.tick_seconds
        ay = (v[1] - p[1]) / sw.tick_seconds
        th = sw.pose[self.i, 2]
        c, s = math.cos(th), math.sin(th)
        return (ax * c + ay * s, -ax * s + ay * c, float(v[2]))

    def wheels(self) -> tuple[float, float]:
        """How far the left and the right wheel have rolled since the start (m), measured.

        The ``wheels`` sense: the wheel encoders, with ``physics.odometry_noise``.
        """
        sw = self._swarm
        sw.check()
        r = sw.rolled[self.i]
        return float(r[0]), float(r[1])
