"""How far robots can travel, as arrays: the clearance kernels for tests and tools.

The flocking attractors (``attractors.py``) call the per-ray clearance helpers of ``rays.py``
inside their own compiled pass; these wrappers give the same measures for any robots and
directions as arrays, so that tests can check them against analytic geometry.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import kernels
from .kernels import INF
from .rays import circles_along, item_lead, item_static, static_clearance, turn_clear
from .scene import Scene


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
