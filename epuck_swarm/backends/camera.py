"""The camera's first hits: what each camera ray meets first, found nearest first.

Marching each of a camera's rays through the lattice finds, per ray, the first occupied cell;
:func:`camera_hits` finds the same hits the other way round, taking the cells and the
bodies around the robot nearest first and stopping once nothing farther can change a ray.
All lengths are in cells.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numba import njit

from .kernels import INF, circle_one, inverse, slab
from .rays import fan, window


def camera_bearings(n_rays: int, fov: float) -> np.ndarray:
    """The camera's ray bearings: every fov / n_rays round the circle, or across a cone."""
    if fov >= 2 * np.pi - 1e-9:
        return np.arange(n_rays) * (2 * np.pi / n_rays)
    return np.linspace(-fov / 2, fov / 2, n_rays)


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
    span, windowed, per_step = fan(n, step, full)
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
