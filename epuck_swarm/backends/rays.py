"""The rays of continuous sensing and the flocking attractors, compiled (numba).

Every sensor and the flocking attractors look along rays from a robot: to the item squares of
the lattice (:func:`.kernels.march_inv`), to the walls, and to the robot's nearest bodies,
each a circle (:func:`circles_along`, which tests a circle only against the rays its angular
window can meet). A fan of rays at fixed angles relative to a robot is a :class:`Rays`. The
clearance helpers measure how far a disc or a carried item can travel along a direction.
All lengths are in cells.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .. import angles
from ..angles import TAU
from ..contract import Kind
from .kernels import INF, circle_one, inverse, march_inv, wall_inv

#: Lateral offsets of the parallel rays that sweep the robot's disc, as fractions of its
#: radius: with items of half a cell (the radius) no item can fall between them.
SWEEP_OFFSETS = (0.0, -0.8, 0.8)
#: Lateral offsets of the rays that sweep a carried item, as fractions of its half width.
ITEM_SWEEP = (0.0, -0.9, 0.9)
#: Lattice cells around a robot's own that its gripper can possibly reach (a 5 x 5 window).
GRIP_WINDOW = 2

_NOTHING, _P, _NP, _ROBOT, _WALL = (int(k) for k in Kind)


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
def fan(n, step, full):  # pragma: no cover
    """A fan of n rays ``step`` apart: its span, whether its rays can be windowed, 1 / step.

    A full circle, or an arc of at most half a turn, can: a circle's window then never
    wraps onto both of the arc's ends (:func:`window`).
    """
    span = (n - 1) * step
    windowed = step > 0 and (full or span <= math.pi + 1e-9)
    return span, windowed, (1.0 / step if windowed else 0.0)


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
    span, windowed, per_step = fan(n, step, full)
    for c in range(nc):
        if nd2[c] >= reach2:
            break
        jc = nj[c]
        if use_include and not include[jc]:
            continue
        fx = cx[jc] - x
        fy = cy[jc] - y
        rr = cr[jc] + inflate
        lo, hi = window(fx, fy, rr, base, step, per_step, n, full, span, windowed)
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
