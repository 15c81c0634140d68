"""Ray casting for all robots at once with numpy: items on the lattice and the walls.

Items are axis-aligned squares centred in their cells, so rays are marched cell by cell
(Amanatides-Woo) and intersected exactly with the square of each occupied cell they enter:
the cost of a ray depends on its length in cells, never on the number of items.
Robots are circles, tested in ``sensing.py`` against each robot's nearest bodies.
Everything here is in cell units and pure numpy, so it is testable against analytic geometry.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

INF = np.inf


def march_lattice(
    lattice: np.ndarray,
    ox: np.ndarray,
    oy: np.ndarray,
    dx: np.ndarray,
    dy: np.ndarray,
    t_max: float | np.ndarray,
    half: float,
) -> tuple[np.ndarray, np.ndarray]:
    """First item square hit by each ray.

    Args:
        lattice: ``(size, size)`` item kinds (0 = empty), indexed ``[x, y]``.
        ox: ray origins, x (cells).
        oy: ray origins, y (cells).
        dx: unit directions, x.
        dy: unit directions, y.
        t_max: ray lengths (cells), scalar or per ray.
        half: half the side of an item square (cells).

    Returns:
        ``(t, cell)``: distance to the hit (``inf`` if none within ``t_max``) and the flat
        index ``x * size + y`` of the hit cell (-1 if none).
    """
    size = lattice.shape[0]
    n = ox.shape[0]
    out_t = np.full(n, INF)
    out_cell = np.full(n, -1, dtype=np.int64)
    if n == 0:
        return out_t, out_cell
    t_max = np.broadcast_to(np.asarray(t_max, dtype=float), (n,))
    flat = lattice.ravel()
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_x = np.where(dx != 0, 1.0 / dx, INF)
        inv_y = np.where(dy != 0, 1.0 / dy, INF)
    ix = np.floor(ox).astype(np.int64)
    iy = np.floor(oy).astype(np.int64)
    step_x = np.where(dx > 0, 1, -1)
    step_y = np.where(dy > 0, 1, -1)
    delta_x = np.abs(inv_x)
    delta_y = np.abs(inv_y)
    with np.errstate(invalid="ignore"):
        next_x = np.where(dx > 0, (ix + 1 - ox) * delta_x, (ox - ix) * delta_x)
        next_y = np.where(dy > 0, (iy + 1 - oy) * delta_y, (oy - iy) * delta_y)
    next_x = np.where(dx == 0, INF, next_x)
    next_y = np.where(dy == 0, INF, next_y)
    idx = np.arange(n)
    # A ray of length L crosses at most |dx| L + |dy| L + 2 cell borders.
    max_iter = int(np.ceil(np.sqrt(2.0) * float(t_max.max()))) + 3
    for _ in range(max_iter):
        if idx.size == 0:
            break
        inside = (ix >= 0) & (ix < size) & (iy >= 0) & (iy < size)
        cell = np.where(inside, ix * size + iy, 0)
        occupied = inside & (flat[cell] != 0)
        if occupied.any():
            o = np.flatnonzero(occupied)
            cx = ix[o] + 0.5
            cy = iy[o] + 0.5
            sx, sy, ivx, ivy = ox[idx[o]], oy[idx[o]], inv_x[o], inv_y[o]
            with np.errstate(invalid="ignore"):
                tx1 = (cx - half - sx) * ivx
                tx2 = (cx + half - sx) * ivx
                ty1 = (cy - half - sy) * ivy
                ty2 = (cy + half - sy) * ivy
            # Parallel rays outside a slab give nan (0 * inf): they miss.
            tx_lo = np.fmin(tx1, tx2)
            tx_hi = np.fmax(tx1, tx2)
            ty_lo = np.fmin(ty1, ty2)
            ty_hi = np.fmax(ty1, ty2)
            par_x = ivx == INF
            par_y = ivy == INF
            tx_lo = np.where(par_x, np.where(np.abs(sx - cx) <= half, -INF, INF), tx_lo)
            tx_hi = np.where(par_x, np.where(np.abs(sx - cx) <= half, INF, -INF), tx_hi)
            ty_lo = np.where(par_y, np.where(np.abs(sy - cy) <= half, -INF, INF), ty_lo)
            ty_hi = np.where(par_y, np.where(np.abs(sy - cy) <= half, INF, -INF), ty_hi)
            t_in = np.maximum(tx_lo, ty_lo)
            t_out = np.minimum(tx_hi, ty_hi)
            hit = (t_in <= t_out) & (t_out >= 0) & (t_in <= t_max[idx[o]])
            if hit.any():
                h = o[hit]
                out_t[idx[h]] = np.maximum(t_in[hit], 0.0)
                out_cell[idx[h]] = cell[h]
                keep = np.ones(idx.size, dtype=bool)
                keep[h] = False
                idx, ix, iy, next_x, next_y = (
                    idx[keep],
                    ix[keep],
                    iy[keep],
                    next_x[keep],
                    next_y[keep],
                )
                step_x, step_y, delta_x, delta_y = (
                    step_x[keep],
                    step_y[keep],
                    delta_x[keep],
                    delta_y[keep],
                )
                inv_x, inv_y, inside = inv_x[keep], inv_y[keep], inside[keep]
        go_x = next_x < next_y
        t_next = np.where(go_x, next_x, next_y)
        alive = (t_next <= t_max[idx]) & inside
        ix = np.where(go_x, ix + step_x, ix)
        iy = np.where(go_x, iy, iy + step_y)
        next_x = np.where(go_x, next_x + delta_x, next_x)
        next_y = np.where(go_x, next_y, next_y + delta_y)
        if not alive.all():
            idx, ix, iy, next_x, next_y = (
                idx[alive],
                ix[alive],
                iy[alive],
                next_x[alive],
                next_y[alive],
            )
            step_x, step_y, delta_x, delta_y = (
                step_x[alive],
                step_y[alive],
                delta_x[alive],
                delta_y[alive],
            )
            inv_x, inv_y = inv_x[alive], inv_y[alive]
    return out_t, out_cell


def walls(
    ox: np.ndarray, oy: np.ndarray, dx: np.ndarray, dy: np.ndarray, size: float, inset: float = 0.0
) -> np.ndarray:
    """Distance along each ray to the arena walls ``[inset, size - inset]^2`` (cells)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.where(dx > 0, (size - inset - ox) / dx, np.where(dx < 0, (inset - ox) / dx, INF))
        ty = np.where(dy > 0, (size - inset - oy) / dy, np.where(dy < 0, (inset - oy) / dy, INF))
    return np.maximum(np.minimum(tx, ty), 0.0)


def neighbour_pairs(centres: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """All ordered index pairs ``(i, j)``, ``i != j``, with centres at most ``radius`` apart."""
    if len(centres) < 2:
        e = np.zeros(0, dtype=np.int64)
        return e, e
    pairs = cKDTree(centres).query_pairs(radius, output_type="ndarray").astype(np.int64)
    i = np.concatenate([pairs[:, 0], pairs[:, 1]])
    j = np.concatenate([pairs[:, 1], pairs[:, 0]])
    return i, j
