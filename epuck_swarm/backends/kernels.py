"""The ray kernels of continuous sensing, compiled with numba: one loop per ray.

Each robot casts a few dozen rays a step (the clearance fan, 8 distance sensors, the camera),
and each ray is a short walk through a handful of lattice cells or a test against the 16
nearest bodies. In numpy every walk step was a dozen array operations over all rays still
alive, whose Python overhead, not their arithmetic, set the cost (``march_lattice`` alone was
a quarter of a 50-robot tick). Compiled, a ray costs what its cells cost. The arithmetic is
IEEE double without fast-math (no reassociation, no fused multiply-add), so the results are
those of the numpy formulas the kernels replaced, to the last bit.

``cache=True`` keeps the compiled code in ``__pycache__``: the first run on a machine compiles
(a few seconds, once), every later process loads it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

INF = math.inf


@njit(cache=True, nogil=True, inline="always")
def _slab(o, inv, c, half):  # pragma: no cover
    """Where a ray enters and leaves the slab ``|u - c| <= half`` along one axis.

    ``inv`` is 1 / the ray's direction on that axis (inf when it runs parallel: then the
    ray is inside the slab all along or never).
    """
    if inv == INF:
        inside = abs(o - c) <= half
        return (-INF, INF) if inside else (INF, -INF)
    t1 = (c - half - o) * inv
    t2 = (c + half - o) * inv
    return min(t1, t2), max(t1, t2)


@njit(cache=True, nogil=True)
def march(flat, size, ox, oy, dx, dy, t_max, half, max_iter, out_t, out_cell):  # pragma: no cover
    """Amanatides-Woo through the lattice for every ray; see ``raycast.march_lattice``.

    ``max_iter`` bounds the cells visited per ray (the caller's bound over all rays).
    Writes ``out_t`` (inf if no hit) and ``out_cell`` (-1).
    """
    for r in range(ox.shape[0]):
        sx, sy, ux, uy, tm = ox[r], oy[r], dx[r], dy[r], t_max[r]
        inv_x = 1.0 / ux if ux != 0 else INF
        inv_y = 1.0 / uy if uy != 0 else INF
        ix = int(math.floor(sx))
        iy = int(math.floor(sy))
        step_x = 1 if ux > 0 else -1
        step_y = 1 if uy > 0 else -1
        delta_x = abs(inv_x)
        delta_y = abs(inv_y)
        if ux == 0:
            next_x = INF
        elif ux > 0:
            next_x = (ix + 1 - sx) * delta_x
        else:
            next_x = (sx - ix) * delta_x
        if uy == 0:
            next_y = INF
        elif uy > 0:
            next_y = (iy + 1 - sy) * delta_y
        else:
            next_y = (sy - iy) * delta_y
        for _ in range(max_iter):
            inside = 0 <= ix < size and 0 <= iy < size
            if inside and flat[ix * size + iy] != 0:
                cx = ix + 0.5
                cy = iy + 0.5
                tx_lo, tx_hi = _slab(sx, inv_x, cx, half)
                ty_lo, ty_hi = _slab(sy, inv_y, cy, half)
                t_in = max(tx_lo, ty_lo)
                t_out = min(tx_hi, ty_hi)
                if t_in <= t_out and t_out >= 0 and t_in <= tm:
                    out_t[r] = max(t_in, 0.0)
                    out_cell[r] = ix * size + iy
                    break
            go_x = next_x < next_y
            t_next = next_x if go_x else next_y
            if go_x:
                ix += step_x
                next_x += delta_x
            else:
                iy += step_y
                next_y += delta_y
            if not (t_next <= tm and inside):
                break


@njit(cache=True, nogil=True)
def circles_first(cx, cy, cr, x, y, j, ok, ux, uy, inflate):  # pragma: no cover
    """Nearest neighbour circle along each robot's rays.

    Args:
        cx: ``(m,)`` the scene's circles: centre x,
        cy: centre y,
        cr: and radius.
        x: ``(n,)`` ray origins (robot centres), x,
        y: and y.
        j: ``(n, q)`` each robot's neighbour circles,
        ok: and which of them are real.
        ux: ``(n, k)`` ray directions, x,
        uy: and y.
        inflate: added to every circle's radius (a disc swept along the ray).

    Returns:
        ``(t, arg)`` each ``(n, k)``: the distance to the first circle hit (inf if none)
        and its column in ``j`` (0 if none, as ``argmin`` over all-inf).
    """
    n, k = ux.shape
    q = j.shape[1]
    out_t = np.full((n, k), INF)
    out_a = np.zeros((n, k), dtype=np.int64)
    for i in range(n):
        for c in range(q):
            if not ok[i, c]:
                continue
            jc = j[i, c]
            fx = cx[jc] - x[i]
            fy = cy[jc] - y[i]
            rr = cr[jc] + inflate
            r2 = rr**2
            d2 = fx * fx + fy * fy
            for a in range(k):
                along = fx * ux[i, a] + fy * uy[i, a]
                perp2 = d2 - along * along
                if perp2 <= r2 and along > 0:
                    t = max(along - math.sqrt(max(r2 - perp2, 0.0)), 0.0)
                    if t < out_t[i, a]:
                        out_t[i, a] = t
                        out_a[i, a] = c
    return out_t, out_a
