"""Continuous sensing for all robots at once: clearance, distance sensors, camera, gripper.

A :class:`Scene` is what the sensors look at in one instant: the item lattice, the robots'
true poses and the circles of every body a ray can hit (robot discs, then carried items),
with one neighbour index (:func:`.kernels.neighbours`) that every query of the instant
shares. The sensors are compiled loops over the robots (numba); each robot's rays are
marched through the lattice, tested against the walls and against its nearest bodies.
All lengths are in cells. The continuous backend calls :func:`sense` once a step and the
flocking attractors (``steering.py``) use :func:`disc_clearance`; tests check both against
analytic geometry.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numba import njit

from .. import angles
from ..angles import TAU
from ..contract import Kind
from . import kernels
from .kernels import INF, circle_one, inverse, march_inv, slab, wall_inv

#: Lateral offsets of the parallel rays that sweep the robot's disc, as fractions of its
#: radius: with items of half a cell (the radius) no item can fall between them.
SWEEP_OFFSETS = (0.0, -0.8, 0.8)
#: Lateral offsets of the rays that sweep a carried item, as fractions of its half width.
ITEM_SWEEP = (0.0, -0.9, 0.9)
#: How many of its nearest bodies a robot's rays are tested against: nearer bodies occlude
#: farther ones, so the nearest few decide every ray in a crowd, and a fixed count keeps
#: the cost per robot flat however dense the swarm.
NEIGHBOURS = 16
#: Lattice cells around a robot's own that its gripper can possibly reach (a 5 x 5 window).
GRIP_WINDOW = 2

_NOTHING, _P, _NP, _ROBOT, _WALL = (int(k) for k in Kind)


class Scene:
    """What the sensors look at this instant (cells, radians).

    Args:
        lattice: ``(size, size)`` item kinds.
        half: half the side of an item square.
        x: ``(n,)`` the robots' true x,
        y: y,
        theta: and heading.
        radius: robot radius.
        circles: ``(m, 3)`` x, y, radius of every body a ray can hit other than items and
            walls: the robots first (row i = robot i), then carried items.
        owner: ``(m,)`` the robot each circle belongs to.

    Attributes:
        reach: how far (centre to centre) the neighbour index looks; a query beyond it
            rebuilds the index.
    """

    def __init__(
        self,
        lattice: np.ndarray,
        half: float,
        x: np.ndarray,
        y: np.ndarray,
        theta: np.ndarray,
        radius: float,
        circles: np.ndarray,
        owner: np.ndarray,
    ):
        c = np.ascontiguousarray(circles, dtype=np.float64).reshape(-1, 3)
        f64 = np.float64
        cx, cy, cr = (np.ascontiguousarray(c[:, k]) for k in range(3))
        self._set(
            lattice,
            half,
            radius,
            np.ascontiguousarray(x, f64),
            np.ascontiguousarray(y, f64),
            np.ascontiguousarray(theta, f64),
            cx,
            cy,
            cr,
            np.ascontiguousarray(owner, dtype=np.int64),
        )

    def _set(self, lattice, half, radius, x, y, theta, cx, cy, cr, owner) -> None:
        self.lattice, self.half, self.radius = lattice, half, radius
        self.flat = np.ascontiguousarray(lattice).ravel()
        self.x, self.y, self.theta = x, y, theta
        self.cx, self.cy, self.cr, self.owner = cx, cy, cr, owner
        self.neighbours = NEIGHBOURS
        self.reach = 0.0
        self._index: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    @classmethod
    def of_swarm(
        cls,
        lattice: np.ndarray,
        half: float,
        pose: np.ndarray,
        radius: float,
        carried: np.ndarray,
        carry: float,
        reach: float,
    ) -> Scene:
        """The scene of a swarm: robot discs, then each carried item ``carry`` cells ahead.

        Built in one compiled pass, with its neighbour index for ``reach``.
        """
        scene = cls.__new__(cls)
        scene._set(lattice, half, radius, *_swarm_circles(pose, carried, radius, half, carry))
        scene.index(reach)
        return scene

    @property
    def circles(self) -> np.ndarray:
        """``(m, 3)`` x, y and radius of every body's circle."""
        return np.column_stack([self.cx, self.cy, self.cr])

    @property
    def size(self) -> int:
        """Lambda."""
        return int(self.lattice.shape[0])

    def index(self, reach: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The shared neighbour index, built once for at least ``reach``.

        Returns:
            ``(j, d2, count)`` of :func:`.kernels.neighbours`.
        """
        if self._index is None or reach > self.reach:
            self.reach = max(reach, self.reach)
            n = self.x.shape[0]
            # The index is over circle centres; the robots' own are rows 0..n-1 of it.
            self._index = kernels.neighbours(
                self.cx, self.cy, self.owner, n, self.neighbours, self.reach, float(self.size)
            )
        return self._index

    def near(self, reach: float) -> tuple[np.ndarray, np.ndarray]:
        """The ``neighbours`` nearest bodies of each robot within ``reach``, not its own.

        Returns:
            ``(j, ok)`` each ``(n, neighbours)``: circle indices and which are real.
        """
        j, d2, _ = self.index(reach)
        return j, d2 < reach * reach


# --------------------------------------------------------------------------- compiled core
@njit(cache=True, nogil=True)
def _swarm_circles(pose, carried, radius, half, carry):  # pragma: no cover
    """The robots' poses and the circles of their discs and carried items, as arrays."""
    n = pose.shape[0]
    m = n
    for i in range(n):
        if carried[i] != 0:
            m += 1
    x, y, th = np.empty(n), np.empty(n), np.empty(n)
    cx, cy, cr = np.empty(m), np.empty(m), np.empty(m)
    owner = np.empty(m, dtype=np.int64)
    k = n
    for i in range(n):
        x[i], y[i], th[i] = pose[i, 0], pose[i, 1], pose[i, 2]
        cx[i], cy[i], cr[i], owner[i] = x[i], y[i], radius, i
        if carried[i] != 0:
            cx[k] = x[i] + carry * math.cos(th[i])
            cy[k] = y[i] + carry * math.sin(th[i])
            cr[k], owner[k] = half, i
            k += 1
    return x, y, th, cx, cy, cr, owner


#: The one angle wrap (``angles.wrap``), compiled for the kernels.
wrap = njit(cache=True, nogil=True)(angles.wrap)


@njit(cache=True, nogil=True)
def rotate(angle, cos_rel, sin_rel, ux, uy):  # pragma: no cover
    """Unit vectors of the rays at ``angle`` + each relative angle (given by cos and sin)."""
    c = math.cos(angle)
    s = math.sin(angle)
    for q in range(cos_rel.shape[0]):
        ux[q] = c * cos_rel[q] - s * sin_rel[q]
        uy[q] = s * cos_rel[q] + c * sin_rel[q]


@njit(cache=True, nogil=True)
def circles_along(
    x,
    y,
    base,
    step,
    full,
    ux,
    uy,
    cx,
    cy,
    cr,
    nj,
    nd2,
    nc,
    reach2,
    inflate,
    include,
    use_include,
    out_t,
    out_c,
):  # pragma: no cover
    """The nearest of a robot's neighbour circles along each of its rays.

    The rays leave (x, y) at angles ``base + q * step``, q = 0 .. n-1 (``ux``, ``uy``);
    ``full`` when they go round the whole circle. A circle of radius R at distance d can
    meet only the rays within asin(R / d) of its centre's direction, so each circle tests
    those (and one more on each side, against rounding), not every ray; ``step <= 0``, or
    an arc wider than half a turn, tests every ray. Circles are grown by ``inflate`` (a
    disc swept along the ray), only those whose centres lie nearer than ``sqrt(reach2)``
    count, and with ``use_include`` only those ``include`` marks. On equal distances the
    nearer circle of the index wins.

    Writes ``out_t`` (distance, inf if none) and ``out_c`` (circle index, -1) per ray.
    """
    n = ux.shape[0]
    for q in range(n):
        out_t[q] = INF
        out_c[q] = -1
    span = (n - 1) * step
    windowed = step > 0 and (full or span <= math.pi + 1e-9)
    per_step = 1.0 / step if windowed else 0.0
    for c in range(nc):
        if nd2[c] >= reach2:
            break
        jc = nj[c]
        if use_include and not include[jc]:
            continue
        fx = cx[jc] - x
        fy = cy[jc] - y
        rr = cr[jc] + inflate
        d2 = fx * fx + fy * fy
        lo = 0
        hi = n - 1
        if windowed and d2 > rr * rr:
            alpha = math.asin(rr / math.sqrt(d2))
            if full:
                b = math.atan2(fy, fx) - base
                b -= TAU * math.floor(b / TAU)  # from ray 0, in [0, 2 pi)
                lo = int(math.floor((b - alpha) * per_step)) - 1
                hi = int(math.ceil((b + alpha) * per_step)) + 1
                if hi - lo + 1 >= n:
                    lo = 0
                    hi = n - 1
            else:
                b = wrap(math.atan2(fy, fx) - base - span / 2.0) + span / 2.0
                lo = max(int(math.floor((b - alpha) * per_step)) - 1, 0)
                hi = min(int(math.ceil((b + alpha) * per_step)) + 1, n - 1)
        for kk in range(lo, hi + 1):
            q = kk if 0 <= kk < n else kk % n
            t = circle_one(fx, fy, rr, ux[q], uy[q])
            if t < out_t[q]:
                out_t[q] = t
                out_c[q] = jc


@njit(cache=True, nogil=True)
def nearest(flat, t_item, cell, t_wall, t_circ, circ, tmax):  # pragma: no cover
    """What a thin ray meets first, from its item, wall and body distances.

    On equal distances an item wins over a body, and a body over a wall.

    Returns:
        ``(t, kind, cell, circle)``: distance (inf if nothing within ``tmax``), Kind value,
        flat lattice cell (-1) and circle index (-1).
    """
    if t_wall > tmax:
        t_wall = INF
    if t_circ > tmax:
        t_circ = INF
    t = min(t_item, t_wall, t_circ)
    if t == INF:
        return INF, _NOTHING, -1, -1
    if t == t_item:
        return t, int(flat[cell]), cell, -1
    if t == t_circ:
        return t, _ROBOT, -1, circ
    return t, _WALL, -1, -1


@njit(cache=True, nogil=True)
def static_clearance(flat, size, half, x, y, r, ux, uy, depth, cap):  # pragma: no cover
    """How far a robot's disc can travel along a direction before it meets an item or a wall.

    Three parallel rays sweep the disc through the lattice; the walls are met by its edge.
    Items beyond ``cap`` are not looked for (a body nearer than that decides the
    clearance anyway): the result is exact where it is below ``cap``, and at least
    ``min(cap, depth)`` otherwise. In [0, depth] (cells).
    """
    static = INF
    limit = min(depth, cap)
    iu, iv = inverse(ux), inverse(uy)
    for k in range(3):
        o = SWEEP_OFFSETS[k] * r
        surface = math.sqrt(r * r - o * o)
        t, _ = march_inv(flat, size, x - o * uy, y + o * ux, ux, uy, iu, iv, limit + surface, half)
        static = min(static, t - surface)
        limit = min(limit, static)
    static = min(static, depth)
    static = min(static, wall_inv(x, y, ux, uy, iu, iv, size, r))
    return min(max(static, 0.0), depth)


@njit(cache=True, nogil=True)
def item_static(flat, size, half, x, y, ux, uy, depth, front, hw, cap):  # pragma: no cover
    """How far a carried item can travel along a direction before it meets an item or a wall.

    A loaded robot that drives along a direction ahead of it pushes its carried item
    first. The item is taken as lying across the direction of travel, its front ``front``
    from the robot's centre and ``hw`` to each side (it sits inside the disc's corridor, so
    the disc's rays see everything beside it); against walls its leading edge is a disc of
    radius ``hw`` centred that far behind its front. Against bodies, see
    :func:`item_lead`. Items beyond ``cap`` are not looked for, as in
    :func:`static_clearance`. Not yet capped at [0, depth].
    """
    best = INF
    limit = min(depth, cap)
    iu, iv = inverse(ux), inverse(uy)
    for k in range(3):
        o = ITEM_SWEEP[k] * hw
        t, _ = march_inv(flat, size, x - o * uy, y + o * ux, ux, uy, iu, iv, limit + front, half)
        best = min(best, t)
        limit = min(limit, best - front)
    best -= front
    return min(best, wall_inv(x, y, ux, uy, iu, iv, size, hw) - item_lead(front, hw))


@njit(cache=True, nogil=True)
def item_lead(front, hw):  # pragma: no cover
    """How far behind a carried item's front its leading edge's disc is centred (cells)."""
    return front - hw


@njit(cache=True, nogil=True)
def turn_clear(flat, size, half, x, y, radius):  # pragma: no cover
    """Whether a robot can turn on the spot: no item or wall within ``radius``.

    Other robots do not count: a turning robot only nudges a neighbour, which gives way.
    """
    if x < radius or y < radius or x > size - radius or y > size - radius:
        return False
    w = int(math.ceil(radius + half))
    fx = int(math.floor(x))
    fy = int(math.floor(y))
    for ax in range(fx - w, fx + w + 1):
        for ay in range(fy - w, fy + w + 1):
            if ax < 0 or ax >= size or ay < 0 or ay >= size or flat[ax * size + ay] == 0:
                continue
            gx = max(abs(ax + 0.5 - x) - half, 0.0)
            gy = max(abs(ay + 0.5 - y) - half, 0.0)
            if math.hypot(gx, gy) < radius:
                return False
    return True


@njit(cache=True, nogil=True)
def grip_cell(flat, size, x, y, th, kind, reach, half_angle):  # pragma: no cover
    """The nearest item of ``kind`` the gripper could take now, or -1.

    Within the cone of ``half_angle`` around the heading and with its centre within
    ``reach`` (body radius plus gripper reach) of the robot's centre; on equal distances
    the first cell of the window in x-major order.
    """
    best = -1
    best_d = INF
    fx = int(math.floor(x))
    fy = int(math.floor(y))
    for ax in range(fx - GRIP_WINDOW, fx + GRIP_WINDOW + 1):
        for ay in range(fy - GRIP_WINDOW, fy + GRIP_WINDOW + 1):
            if ax < 0 or ax >= size or ay < 0 or ay >= size:
                continue
            k = flat[ax * size + ay]
            if k == 0 or (kind != 0 and k != kind):
                continue
            dx = ax + 0.5 - x
            dy = ay + 0.5 - y
            d = math.hypot(dx, dy)
            if d <= reach and abs(wrap(math.atan2(dy, dx) - th)) <= half_angle and d < best_d:
                best = ax * size + ay
                best_d = d
    return best


@njit(cache=True, nogil=True)
def window(ex, ey, rr, base, step, per_step, n, full, span, windowed):  # pragma: no cover
    """The rays (first, last index) that a circle of radius rr centred at e can meet.

    The rays leave the origin at ``base + q * step``; within asin(rr / |e|) of the centre's
    direction, and one more on each side against rounding. Every ray when the origin lies
    inside the circle or the rays are not windowed (see :func:`circles_along`). With
    ``full`` the last index may exceed n - 1 (it wraps round).
    """
    d2 = ex * ex + ey * ey
    if not windowed or d2 <= rr * rr:
        return 0, n - 1
    alpha = math.asin(rr / math.sqrt(d2))
    if full:
        b = math.atan2(ey, ex) - base
        b -= TAU * math.floor(b / TAU)  # from ray 0, in [0, 2 pi)
        lo = int(math.floor((b - alpha) * per_step)) - 1
        hi = int(math.ceil((b + alpha) * per_step)) + 1
        if hi - lo + 1 >= n:
            return 0, n - 1
        return lo, hi
    b = wrap(math.atan2(ey, ex) - base - span / 2.0) + span / 2.0
    return (
        max(int(math.floor((b - alpha) * per_step)) - 1, 0),
        min(int(math.ceil((b + alpha) * per_step)) + 1, n - 1),
    )


@njit(cache=True, nogil=True)
def camera_hits(
    flat,
    size,
    occ_half,
    x,
    y,
    base,
    step,
    full,
    ux,
    uy,
    cx,
    cy,
    cr,
    nj,
    nd2,
    nc,
    reach2,
    tmax,
    off_x,
    off_y,
    off_lb,
    hit,
):  # pragma: no cover
    """What each camera ray meets first: an item's cell, or a body, or nothing.

    The same first hits as marching every ray through the lattice and testing it against
    the robot's neighbour circles, found the other way round: the cells around the robot
    are taken nearest first (``off_*``, sorted by the least distance any point of the
    robot's cell can have to their square), and so are its neighbour circles (``nj``,
    ``nd2``, ``nc``: its row of the index; only centres nearer than ``sqrt(reach2)``);
    each occupied cell or circle is tested only against the rays its angular window can
    meet, and once the next lies farther than every ray's hit so far, none can change. An
    item wins a tie with a body; of two bodies the one first in the index.

    Writes ``hit``: per ray the flat cell index, ``size * size + circle`` for a body, or -1.
    """
    n = ux.shape[0]
    n_cells = size * size
    lim = np.empty(n)
    inv_x = np.empty(n)
    inv_y = np.empty(n)
    for q in range(n):
        inv_x[q] = inverse(ux[q])
        inv_y[q] = inverse(uy[q])
        lim[q] = tmax
        hit[q] = -1
    span = (n - 1) * step
    windowed = step > 0 and (full or span <= math.pi + 1e-9)
    per_step = 1.0 / step if windowed else 0.0
    reach = occ_half * math.sqrt(2.0)  # the square's bounding circle
    fx = int(math.floor(x))
    fy = int(math.floor(y))
    worst = tmax
    level = -1.0
    c = 0  # the next neighbour circle
    n_off = off_lb.shape[0]
    for o in range(n_off + 1):
        lb = off_lb[o] if o < n_off else INF
        # the bodies whose nearest point is nearer than this cell's first
        while c < nc and nd2[c] < reach2:
            jc = nj[c]
            ex = cx[jc] - x
            ey = cy[jc] - y
            rr = cr[jc]
            near = math.sqrt(nd2[c]) - rr
            if near > lb:
                break
            c += 1
            if near > worst:
                continue
            lo, hi = window(ex, ey, rr, base, step, per_step, n, full, span, windowed)
            for kk in range(lo, hi + 1):
                q = kk if 0 <= kk < n else kk % n
                t = circle_one(ex, ey, rr, ux[q], uy[q])
                if t < lim[q]:
                    lim[q] = t
                    hit[q] = n_cells + jc
        if o == n_off:
            break
        if lb > level:  # a new ring of cells: is any ray still open that far?
            level = lb
            worst = 0.0
            for q in range(n):
                worst = max(worst, lim[q])
        if lb > worst:
            break
        ax = fx + off_x[o]
        ay = fy + off_y[o]
        if ax < 0 or ax >= size or ay < 0 or ay >= size or flat[ax * size + ay] == 0:
            continue
        sx = ax + 0.5
        sy = ay + 0.5
        lo, hi = window(sx - x, sy - y, reach, base, step, per_step, n, full, span, windowed)
        key = ax * size + ay
        for kk in range(lo, hi + 1):
            q = kk if 0 <= kk < n else kk % n
            tx_lo, tx_hi = slab(x, inv_x[q], sx, occ_half)
            ty_lo, ty_hi = slab(y, inv_y[q], sy, occ_half)
            t_in = max(tx_lo, ty_lo)
            t_out = min(tx_hi, ty_hi)
            if t_in > t_out or t_out < 0:
                continue
            t = max(t_in, 0.0)
            if t < lim[q] or (t == lim[q] and (hit[q] < 0 or hit[q] >= n_cells)):
                lim[q] = t
                hit[q] = key


@lru_cache(maxsize=8)
def _offsets(tmax: float, occ_half: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return sweep_offsets(tmax, occ_half)


def sweep_offsets(tmax: float, occ_half: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The cells around a robot's own, nearest first, for :func:`camera_hits`.

    Each offset's key is the least distance from any point of the robot's cell to the
    square of half side ``occ_half`` centred in the offset cell; only those within
    ``tmax`` are kept.
    """
    r = int(math.ceil(tmax + occ_half + 1))
    d = np.arange(-r, r + 1)
    dx, dy = (a.ravel() for a in np.meshgrid(d, d, indexing="ij"))
    lb = np.hypot(
        np.maximum(np.abs(dx) - 0.5 - occ_half, 0.0), np.maximum(np.abs(dy) - 0.5 - occ_half, 0.0)
    )
    keep = lb <= tmax
    order = np.lexsort((dy[keep], dx[keep], lb[keep]))
    return (
        dx[keep][order].astype(np.int64),
        dy[keep][order].astype(np.int64),
        lb[keep][order].astype(np.float64),
    )


@njit(cache=True, nogil=True)
def _sense(
    flat,
    size,
    half,
    occ_half,
    x,
    y,
    th,
    radius,
    cx,
    cy,
    cr,
    nj,
    nd2,
    nc,
    prox_c,
    prox_s,
    prox_step,
    prox_full,
    prox_range,
    cam_c,
    cam_s,
    cam_step,
    cam_full,
    cam_range,
    off_x,
    off_y,
    off_lb,
    grip_reach,
    grip_half_angle,
    sinks,
    sink_reach,
    prox_k,
    prox_kind,
    cam_kind,
    cam_bear,
    cam_dist,
    cam_n,
    grip,
    beacon,
):  # pragma: no cover
    n = x.shape[0]
    prox_t = prox_range + radius
    prox_reach2 = (prox_t + radius) ** 2
    cam_t = cam_range + half * math.sqrt(2.0)
    cam_reach2 = (cam_t + radius) ** 2
    n_prox = prox_c.shape[0]
    n_rays = cam_c.shape[0]
    none = np.ones(0, dtype=np.bool_)
    pux = np.empty(n_prox)
    puy = np.empty(n_prox)
    pt = np.empty(n_prox)
    pc = np.empty(n_prox, dtype=np.int64)
    ux = np.empty(n_rays)
    uy = np.empty(n_rays)
    keys = np.empty(n_rays, dtype=np.int64)
    hits = np.empty(n_rays, dtype=np.int64)
    dist = np.empty(n_rays)
    bear = np.empty(n_rays)
    kinds = np.empty(n_rays, dtype=np.int64)
    n_cells = size * size
    p_base = math.atan2(prox_s[0], prox_c[0]) if n_prox else 0.0
    c_base = math.atan2(cam_s[0], cam_c[0]) if n_rays else 0.0
    for i in range(n):
        xi, yi, ti = x[i], y[i], th[i]
        row_j, row_d, row_c = nj[i], nd2[i], nc[i]
        # the distance sensors, from the body's surface
        rotate(ti, prox_c, prox_s, pux, puy)
        circles_along(
            xi,
            yi,
            ti + p_base,
            prox_step,
            prox_full,
            pux,
            puy,
            cx,
            cy,
            cr,
            row_j,
            row_d,
            row_c,
            prox_reach2,
            0.0,
            none,
            False,
            pt,
            pc,
        )
        for s in range(n_prox):
            u, v = pux[s], puy[s]
            iu, iv = inverse(u), inverse(v)
            t_item, cell = march_inv(flat, size, xi, yi, u, v, iu, iv, prox_t, half)
            t_wall = wall_inv(xi, yi, u, v, iu, iv, size, 0.0)
            t, kind, _, _ = nearest(flat, t_item, cell, t_wall, pt[s], pc[s], prox_t)
            if t == INF:
                prox_k[i, s] = 0.0
                prox_kind[i, s] = _NOTHING
            else:
                prox_k[i, s] = min(max(1.0 - (t - radius) / prox_range, 0.0), 1.0)
                prox_kind[i, s] = kind
        # the camera: every object some ray meets first, once
        rotate(ti, cam_c, cam_s, ux, uy)
        camera_hits(
            flat,
            size,
            occ_half,
            xi,
            yi,
            ti + c_base,
            cam_step,
            cam_full,
            ux,
            uy,
            cx,
            cy,
            cr,
            row_j,
            row_d,
            row_c,
            cam_reach2,
            cam_t,
            off_x,
            off_y,
            off_lb,
            hits,
        )
        nk = 0
        last = -1
        for s in range(n_rays):
            key = hits[s]
            if key < 0 or key == last:  # neighbouring rays mostly meet the same object
                continue
            if key >= n_cells:  # a body, unless the wall comes first (a body wins that tie)
                u, v = ux[s], uy[s]
                jc = key - n_cells
                t = circle_one(cx[jc] - xi, cy[jc] - yi, cr[jc], u, v)
                if t > wall_inv(xi, yi, u, v, inverse(u), inverse(v), size, 0.0):
                    continue
            last = key
            seen = False
            for q in range(nk):
                if keys[q] == key:
                    seen = True
                    break
            if not seen:
                keys[nk] = key
                nk += 1
        keys[:nk].sort()  # items by cell, then bodies by circle, as ties are resolved
        m = 0
        for q in range(nk):
            key = keys[q]
            if key < n_cells:
                ox = key // size + 0.5
                oy = key % size + 0.5
                kind = int(flat[key])
            else:
                ox = cx[key - n_cells]
                oy = cy[key - n_cells]
                kind = _ROBOT
            dx = ox - xi
            dy = oy - yi
            d = math.hypot(dx, dy)
            if d > cam_range:
                continue
            # stable insertion by distance: nearest first, ties in key order
            p = m
            while p > 0 and dist[p - 1] > d:
                dist[p] = dist[p - 1]
                bear[p] = bear[p - 1]
                kinds[p] = kinds[p - 1]
                p -= 1
            dist[p] = d
            bear[p] = wrap(math.atan2(dy, dx) - ti)
            kinds[p] = kind
            m += 1
        cam_n[i] = m
        for q in range(m):
            cam_kind[i, q] = kinds[q]
            cam_bear[i, q] = bear[q]
            cam_dist[i, q] = dist[q]
        # the gripper: which kinds it could take now
        reach = radius + grip_reach
        grip[i, 0] = grip_cell(flat, size, xi, yi, ti, _P, reach, grip_half_angle) >= 0
        grip[i, 1] = grip_cell(flat, size, xi, yi, ti, _NP, reach, grip_half_angle) >= 0
        # the sink beacons: bearing and distance to the centre, and whether in reach
        for s in range(sinks.shape[0]):
            x0, y0, x1, y1 = sinks[s, 0], sinks[s, 1], sinks[s, 2], sinks[s, 3]
            dx = (x0 + x1) / 2.0 - xi
            dy = (y0 + y1) / 2.0 - yi
            beacon[i, s, 0] = wrap(math.atan2(dy, dx) - ti)
            beacon[i, s, 1] = math.hypot(dx, dy)
            gx = max(max(x0 - xi, 0.0), xi - x1)
            gy = max(max(y0 - yi, 0.0), yi - y1)
            beacon[i, s, 2] = 1.0 if math.hypot(gx, gy) <= sink_reach else 0.0


# ------------------------------------------------------------------------------ the sensors
@dataclass
class Readings:
    """Every robot's raw sensor readings of one instant, as arrays.

    The backend builds the Perceptions from them.

    Attributes:
        proximity: ``(n, 8)`` k_j in [0, 1].
        proximity_kinds: ``(n, 8)`` Kind values of what each distance sensor sees.
        camera_kind: ``(n, d)`` Kind values of the camera's detections, nearest first,
        camera_bearing: their bearings (rad),
        camera_distance: and distances (cells),
        camera_count: ``(n,)`` and how many of each row are real.
        grip: ``(n, 2)`` whether the gripper could take a P item, an NP item.
        beacons: ``(n, sinks, 3)`` bearing, distance and at-sink (0 or 1) per sink.
    """

    proximity: np.ndarray
    proximity_kinds: np.ndarray
    camera_kind: np.ndarray
    camera_bearing: np.ndarray
    camera_distance: np.ndarray
    camera_count: np.ndarray
    grip: np.ndarray
    beacons: np.ndarray


def camera_bearings(n_rays: int, fov: float) -> np.ndarray:
    """The camera's ray bearings: every fov / n_rays round the circle, or across a cone."""
    if fov >= 2 * np.pi - 1e-9:
        return np.arange(n_rays) * (2 * np.pi / n_rays)
    return np.linspace(-fov / 2, fov / 2, n_rays)


def index_reach(
    sensor_range: float,
    camera_range: float,
    depth: float,
    radius: float,
    half: float,
    carry_front: float,
) -> float:
    """The farthest any query of a step looks for bodies (centre to centre, cells).

    Distance sensors reach range + 2 radii, the camera its range + an item's half
    diagonal + a radius, the disc's clearance depth + 3 radii and a carried item's
    depth + 2 radii + its front: one index at the largest serves them all.
    """
    return max(
        sensor_range + 2 * radius,
        camera_range + half * math.sqrt(2.0) + radius,
        depth + 3 * radius,
        depth + 2 * radius + carry_front,
    )


@dataclass(frozen=True)
class Rays:
    """A fan of rays at fixed angles relative to a robot's heading (or any base direction).

    Attributes:
        cos: ``(k,)`` cosines of the relative angles,
        sin: and sines.
        step: their spacing when it is uniform (rad), else 0 (then every body is tested
            against every ray).
        full: whether they go round the whole circle.
    """

    cos: np.ndarray
    sin: np.ndarray
    step: float
    full: bool

    @classmethod
    def at(cls, rel: np.ndarray) -> Rays:
        """The rays at relative angles ``rel`` (rad, increasing)."""
        rel = np.asarray(rel, dtype=np.float64)
        step, full = 0.0, False
        if rel.size >= 2:
            gaps = np.diff(rel)
            if np.allclose(gaps, gaps[0], rtol=0, atol=1e-12) and gaps[0] > 0:
                step = float(gaps[0])
                full = abs(step * rel.size - 2 * math.pi) < 1e-9
        return cls(np.cos(rel), np.sin(rel), step, full)


def sense(
    scene: Scene,
    proximity: Rays,
    sensor_range: float,
    camera: Rays,
    camera_range: float,
    occluder_half: float,
    grip_reach: float,
    grip_half_angle: float,
    sinks: np.ndarray,
    sink_reach: float,
) -> Readings:
    """Every sensor of every robot in one compiled pass.

    Args:
        scene: what the sensors look at.
        proximity: the distance sensors' rays (relative to the heading).
        sensor_range: distance-sensor range from the body's surface (cells).
        camera: the camera's rays (:func:`camera_bearings`).
        camera_range: centre to centre (cells).
        occluder_half: half the side of the square an item hides what lies behind it with.
        grip_reach: how far the gripper reaches beyond the body's surface (cells).
        grip_half_angle: the gripper cone's half width (rad).
        sinks: ``(s, 4)`` each sink's x0, y0, x1, y1 (cells).
        sink_reach: distance from a sink's rectangle within which a robot is at it.
    """
    n = scene.x.shape[0]
    k = proximity.cos.shape[0]
    d = camera.cos.shape[0]
    j, d2, count = scene.index(
        max(
            sensor_range + 2 * scene.radius,
            camera_range + scene.half * math.sqrt(2.0) + scene.radius,
        )
    )
    r = Readings(
        np.zeros((n, k)),
        np.zeros((n, k), dtype=np.int64),
        np.zeros((n, d), dtype=np.int64),
        np.zeros((n, d)),
        np.zeros((n, d)),
        np.zeros(n, dtype=np.int64),
        np.zeros((n, 2), dtype=np.bool_),
        np.zeros((n, sinks.shape[0], 3)),
    )
    _sense(
        scene.flat,
        scene.size,
        scene.half,
        float(occluder_half),
        scene.x,
        scene.y,
        scene.theta,
        scene.radius,
        scene.cx,
        scene.cy,
        scene.cr,
        j,
        d2,
        count,
        proximity.cos,
        proximity.sin,
        proximity.step,
        proximity.full,
        float(sensor_range),
        camera.cos,
        camera.sin,
        camera.step,
        camera.full,
        float(camera_range),
        *_offsets(camera_range + scene.half * math.sqrt(2.0), float(occluder_half)),
        float(grip_reach),
        float(grip_half_angle),
        np.ascontiguousarray(sinks, np.float64),
        float(sink_reach),
        r.proximity,
        r.proximity_kinds,
        r.camera_kind,
        r.camera_bearing,
        r.camera_distance,
        r.camera_count,
        r.grip,
        r.beacons,
    )
    return r


# -------------------------------------------------------- array views, for tests and tools
@njit(cache=True, nogil=True)
def _clearance(
    flat,
    size,
    half,
    x,
    y,
    r,
    angles,
    depth,
    cx,
    cy,
    cr,
    nj,
    nd2,
    nc,
    reach2,
    include,
    use_include,
    static,
    bodies,
):  # pragma: no cover
    k = angles.shape[1]
    ux = np.empty(k)
    uy = np.empty(k)
    t = np.empty(k)
    c = np.empty(k, dtype=np.int64)
    for i in range(angles.shape[0]):
        for q in range(k):
            ux[q] = math.cos(angles[i, q])
            uy[q] = math.sin(angles[i, q])
            static[i, q] = static_clearance(
                flat, size, half, x[i], y[i], r, ux[q], uy[q], depth, INF
            )
        circles_along(
            x[i],
            y[i],
            0.0,
            0.0,
            False,
            ux,
            uy,
            cx,
            cy,
            cr,
            nj[i],
            nd2[i],
            nc[i],
            reach2,
            r,
            include,
            use_include,
            t,
            c,
        )
        for q in range(k):
            bodies[i, q] = min(max(t[q], 0.0), depth)


def clearance(
    scene: Scene,
    angles: np.ndarray,
    depth: float,
    bodies: bool = True,
    include: np.ndarray | None = None,
):
    """How far each robot's disc can travel along each direction before touching (cells).

    Args:
        scene: the bodies and items.
        angles: ``(n, k)`` world directions.
        depth: eta; results are capped there.
        bodies: True: one array, the travel before the disc touches anything. False: the
            pair ``(static, bodies)``: before it touches an item or a wall, and before it
            touches another robot or a carried item, kept apart because robots move out of
            the way and items do not.
        include: ``(m,)`` which circles of the scene count as obstacles (default all).
    """
    angles = np.ascontiguousarray(angles, dtype=np.float64)
    reach = depth + 3 * scene.radius
    j, d2, count = scene.index(reach)
    static, others = np.zeros(angles.shape), np.zeros(angles.shape)
    use = include is not None
    inc = np.ascontiguousarray(include if use else np.ones(0, dtype=np.bool_), dtype=np.bool_)
    _clearance(
        scene.flat,
        scene.size,
        scene.half,
        scene.x,
        scene.y,
        scene.radius,
        angles,
        float(depth),
        scene.cx,
        scene.cy,
        scene.cr,
        j,
        d2,
        count,
        reach * reach,
        inc,
        use,
        static,
        others,
    )
    return np.minimum(static, others) if bodies else (static, others)


@njit(cache=True, nogil=True)
def _front(
    flat, size, half, x, y, rows, angles, depth, front, hw, cx, cy, cr, nj, nd2, nc, reach2, out
):  # pragma: no cover
    k = angles.shape[1]
    ux = np.empty(k)
    uy = np.empty(k)
    t = np.empty(k)
    c = np.empty(k, dtype=np.int64)
    none = np.ones(0, dtype=np.bool_)
    for a in range(rows.shape[0]):
        i = rows[a]
        for q in range(k):
            ux[q] = math.cos(angles[a, q])
            uy[q] = math.sin(angles[a, q])
        circles_along(
            x[i],
            y[i],
            0.0,
            0.0,
            False,
            ux,
            uy,
            cx,
            cy,
            cr,
            nj[i],
            nd2[i],
            nc[i],
            reach2,
            hw,
            none,
            False,
            t,
            c,
        )
        for q in range(k):
            best = item_static(flat, size, half, x[i], y[i], ux[q], uy[q], depth, front, hw, INF)
            best = min(best, t[q] - item_lead(front, hw))
            out[a, q] = min(max(best, 0.0), depth)


def front_clearance(
    scene: Scene,
    rows: np.ndarray,
    angles: np.ndarray,
    depth: float,
    front: float,
    half_width: float,
) -> np.ndarray:
    """How far each of ``rows``' carried items can travel along each direction (cells).

    See :func:`item_static`; ``angles`` is ``(len(rows), k)``; bodies count too.
    """
    reach = depth + 2 * scene.radius + front
    j, d2, count = scene.index(reach)
    angles = np.ascontiguousarray(np.reshape(angles, (np.size(rows), -1)), dtype=np.float64)
    out = np.zeros(angles.shape)
    _front(
        scene.flat,
        scene.size,
        scene.half,
        scene.x,
        scene.y,
        np.ascontiguousarray(rows, dtype=np.int64),
        angles,
        float(depth),
        float(front),
        float(half_width),
        scene.cx,
        scene.cy,
        scene.cr,
        j,
        d2,
        count,
        reach * reach,
        out,
    )
    return out


def rotation_clear(scene: Scene, rows: np.ndarray, radius: float) -> np.ndarray:
    """Whether each robot of ``rows`` can turn on the spot (:func:`turn_clear`)."""
    return np.array(
        [
            turn_clear(scene.flat, scene.size, scene.half, scene.x[i], scene.y[i], float(radius))
            for i in np.asarray(rows).tolist()
        ],
        dtype=bool,
    )


def _circles_first(
    scene: Scene, j: np.ndarray, ok: np.ndarray, ux: np.ndarray, uy: np.ndarray, inflate: float
) -> tuple[np.ndarray, np.ndarray]:
    """The nearest of each robot's neighbour circles along each of its rays (tests)."""
    return kernels.circles_first(
        scene.cx,
        scene.cy,
        scene.cr,
        scene.x,
        scene.y,
        np.ascontiguousarray(j, np.int64),
        np.ascontiguousarray(ok),
        np.ascontiguousarray(ux),
        np.ascontiguousarray(uy),
        float(inflate),
    )
