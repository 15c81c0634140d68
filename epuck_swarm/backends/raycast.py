"""Ray casting for all robots at once with numpy: items on the lattice and the walls.

Items are axis-aligned squares centred in their cells, so rays are marched cell by cell
(Amanatides-Woo) and intersected exactly with the square of each occupied cell they enter:
the cost of a ray depends on its length in cells, never on the number of items (the loop is
compiled, ``kernels.py``). Robots are circles, tested in ``sensing.py`` against each robot's
nearest bodies. Everything here is in cell units, so it is testable against analytic
geometry.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from . import kernels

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
    n = ox.shape[0]
    out_t = np.full(n, INF)
    out_cell = np.full(n, -1, dtype=np.int64)
    if n == 0:
        return out_t, out_cell
    t_max = np.broadcast_to(np.asarray(t_max, dtype=float), (n,))
    # A ray of length L crosses at most |dx| L + |dy| L + 2 cell borders.
    max_iter = int(np.ceil(np.sqrt(2.0) * float(t_max.max()))) + 3
    f64 = np.float64
    kernels.march(
        np.ascontiguousarray(lattice).ravel(),
        lattice.shape[0],
        np.ascontiguousarray(ox, f64),
        np.ascontiguousarray(oy, f64),
        np.ascontiguousarray(dx, f64),
        np.ascontiguousarray(dy, f64),
        np.ascontiguousarray(t_max, f64),
        float(half),
        max_iter,
        out_t,
        out_cell,
    )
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
