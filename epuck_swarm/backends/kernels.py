"""The ray and neighbour primitives of continuous sensing, compiled with numba.

Every sensor and the flocking attractors ask the same three questions along a ray from a
robot: where it first meets an item square of the lattice (an Amanatides-Woo walk through
the cells it crosses, so its cost is its length in cells, never the number of items), where
it meets the arena's walls, and where it meets one of the robot's nearest bodies (robot
discs and carried items, as circles). The bodies come from one neighbour index a step
(:func:`neighbours`): a bucket grid over the arena, each robot's ``K`` nearest circles
within a reach, nearest first, so a nearer body is found before a farther one and the cost
per robot stays flat however dense the swarm.

All lengths are in cells. The arithmetic is IEEE double without fast-math (no
reassociation, no fused multiply-add), so a kernel gives the same bits in every process.
``cache=True`` keeps the compiled code in ``__pycache__``: the first run on a machine
compiles (once), every later process loads it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

INF = math.inf


@njit(cache=True, nogil=True)
def slab(o, inv, c, half):  # pragma: no cover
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
def inverse(u):  # pragma: no cover
    """1 / u, or inf for a ray that runs parallel to that axis."""
    return 1.0 / u if u != 0 else INF


@njit(cache=True, nogil=True)
def march_one(flat, size, sx, sy, ux, uy, tm, half):  # pragma: no cover
    """The first item square of half side ``half`` along one ray, within ``tm``.

    Args:
        flat: the lattice, raveled (``x * size + y``); 0 is an empty cell.
        size: Lambda.
        sx: ray origin x,
        sy: and y (cells; inside the arena).
        ux: unit direction x,
        uy: and y.
        tm: ray length (cells).
        half: half the side of the square each item blocks the ray with.

    Returns:
        ``(t, cell)``: distance to the hit (inf if none) and its flat cell index (-1).
    """
    return march_inv(flat, size, sx, sy, ux, uy, inverse(ux), inverse(uy), tm, half)


@njit(cache=True, nogil=True)
def march_inv(flat, size, sx, sy, ux, uy, inv_x, inv_y, tm, half):  # pragma: no cover
    """:func:`march_one` with the direction's inverses given (:func:`inverse`).

    A ray's walls and its march share them: a division costs as much as the rest of a
    short march.
    """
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
    # A ray of length L crosses at most |ux| L + |uy| L + 2 cell borders.
    for _ in range(int(math.ceil(math.sqrt(2.0) * tm)) + 3):
        inside = 0 <= ix < size and 0 <= iy < size
        if inside and flat[ix * size + iy] != 0:
            tx_lo, tx_hi = slab(sx, inv_x, ix + 0.5, half)
            ty_lo, ty_hi = slab(sy, inv_y, iy + 0.5, half)
            t_in = max(tx_lo, ty_lo)
            t_out = min(tx_hi, ty_hi)
            if t_in <= t_out and t_out >= 0 and t_in <= tm:
                return max(t_in, 0.0), ix * size + iy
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
    return INF, -1


@njit(cache=True, nogil=True)
def march(flat, size, ox, oy, dx, dy, t_max, half, out_t, out_cell):  # pragma: no cover
    """:func:`march_one` for every ray; writes ``out_t`` and ``out_cell``."""
    for r in range(ox.shape[0]):
        out_t[r], out_cell[r] = march_one(flat, size, ox[r], oy[r], dx[r], dy[r], t_max[r], half)


def march_lattice(lattice, ox, oy, dx, dy, t_max, half):
    """The first item square hit by each ray (:func:`march_one` over arrays).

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
    n = np.shape(ox)[0]
    out_t = np.full(n, INF)
    out_cell = np.full(n, -1, dtype=np.int64)
    f64 = np.float64
    t_max = np.broadcast_to(np.asarray(t_max, dtype=f64), (n,))
    march(
        np.ascontiguousarray(lattice).ravel(),
        lattice.shape[0],
        np.ascontiguousarray(ox, f64),
        np.ascontiguousarray(oy, f64),
        np.ascontiguousarray(dx, f64),
        np.ascontiguousarray(dy, f64),
        np.ascontiguousarray(t_max),
        float(half),
        out_t,
        out_cell,
    )
    return out_t, out_cell


@njit(cache=True, nogil=True)
def wall_one(ox, oy, ux, uy, size, inset):  # pragma: no cover
    """Distance along a ray to the walls ``[inset, size - inset]^2`` (cells, >= 0)."""
    return wall_inv(ox, oy, ux, uy, inverse(ux), inverse(uy), size, inset)


@njit(cache=True, nogil=True)
def wall_inv(ox, oy, ux, uy, inv_x, inv_y, size, inset):  # pragma: no cover
    """:func:`wall_one` with the direction's inverses given (:func:`inverse`)."""
    if ux > 0:
        tx = (size - inset - ox) * inv_x
    elif ux < 0:
        tx = (inset - ox) * inv_x
    else:
        tx = INF
    if uy > 0:
        ty = (size - inset - oy) * inv_y
    elif uy < 0:
        ty = (inset - oy) * inv_y
    else:
        ty = INF
    return max(min(tx, ty), 0.0)


@njit(cache=True, nogil=True)
def circle_one(fx, fy, rr, ux, uy):  # pragma: no cover
    """Distance along a ray from the origin to a circle of radius ``rr`` centred at f.

    Returns inf when the ray misses it or the circle lies behind; 0 when the origin is
    inside it and the centre ahead.
    """
    along = fx * ux + fy * uy
    perp2 = (fx * fx + fy * fy) - along * along
    r2 = rr**2
    if perp2 <= r2 and along > 0:
        return max(along - math.sqrt(max(r2 - perp2, 0.0)), 0.0)
    return INF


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
            for a in range(k):
                t = circle_one(fx, fy, rr, ux[i, a], uy[i, a])
                if t < out_t[i, a]:
                    out_t[i, a] = t
                    out_a[i, a] = c
    return out_t, out_a


#: The neighbour index's bucket side (cells): a crowd's 16 nearest bodies lie within a few
#: cells, so the search stops after a few rings of small buckets.
BUCKET = 2.0


@njit(cache=True, nogil=True)
def _first_at_least(keys, key, lo, hi):  # pragma: no cover
    """The first position in ``keys[lo:hi]`` (sorted) whose key is at least ``key``."""
    while lo < hi:
        mid = (lo + hi) // 2
        if keys[mid] < key:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(cache=True, nogil=True)
def neighbours(cx, cy, owner, n, k, reach, size):  # pragma: no cover
    """Each robot's ``k`` nearest circles within ``reach`` (centre to centre), not its own.

    One bucket grid over the arena (:data:`BUCKET` wide); a robot looks through rings of
    buckets around its own, nearest ring first, and stops once its list is full and the
    next ring lies farther than its ``k``-th body, or beyond ``reach``. Each candidate is
    inserted into the list by distance; equal distances keep the order of the circles'
    indices.

    The grid is held as the circles sorted by bucket (a bucket's circles in index order),
    so building it costs the circles' count (and the grid's side), not the arena's area: a
    column of a ring's buckets is one contiguous run of that order, found by binary search
    within the column's circles.

    Args:
        cx: ``(m,)`` circle centres x,
        cy: and y; the first ``n`` circles are the robots' discs (circle i is robot i).
        owner: ``(m,)`` the robot each circle belongs to.
        n: number of robots.
        k: list length.
        reach: the largest centre distance kept (cells).
        size: Lambda.

    Returns:
        ``(j, d2, count)``: ``(n, k)`` circle indices and squared distances, nearest
        first, and ``(n,)`` how many of each row are real.
    """
    m = cx.shape[0]
    side = BUCKET
    nb = max(int(size / side) + 1, 1)
    bucket = np.empty(m, dtype=np.int64)
    for c in range(m):
        bx = min(max(int(cx[c] / side), 0), nb - 1)
        by = min(max(int(cy[c] / side), 0), nb - 1)
        bucket[c] = bx * nb + by
    order = np.argsort(bucket, kind="mergesort")  # stable: index order within a bucket
    keys = bucket[order]
    column = np.zeros(nb + 1, dtype=np.int64)  # column ax's circles: column[ax]:column[ax + 1]
    for c in range(m):
        column[bucket[c] // nb + 1] += 1
    for b in range(nb):
        column[b + 1] += column[b]
    j = np.zeros((n, k), dtype=np.int64)
    d2 = np.full((n, k), INF)
    count = np.zeros(n, dtype=np.int64)
    r2 = reach * reach
    rings = int(math.ceil(reach / side)) + 1
    lj = np.zeros(k, dtype=np.int64)  # this robot's list, nearest first
    ld = np.empty(k)
    for i in range(n):
        px, py = cx[i], cy[i]
        bx = min(max(int(px / side), 0), nb - 1)
        by = min(max(int(py / side), 0), nb - 1)
        cnt = 0
        worst = r2  # a candidate must be nearer than this to enter
        for ring in range(rings + 1):
            # Every point of this ring's buckets lies at least (ring - 1) sides away.
            near = max(ring - 1, 0) * side
            if near * near > worst:
                break
            for ax in range(bx - ring, bx + ring + 1):
                if ax < 0 or ax >= nb or column[ax] == column[ax + 1]:
                    continue
                edge = ring == 0 or ax == bx - ring or ax == bx + ring
                # the ring's buckets in this column: all of it on the ring's edge columns,
                # else its two ends (each run [a0, a1] of rows is contiguous in ``keys``)
                for part in range(1 if edge else 2):
                    if edge:
                        a0 = max(by - ring, 0)
                        a1 = min(by + ring, nb - 1)
                    else:
                        a0 = by - ring if part == 0 else by + ring
                        a1 = a0
                        if a0 < 0 or a0 >= nb:
                            continue
                    if a0 > a1:
                        continue
                    s0 = _first_at_least(keys, ax * nb + a0, column[ax], column[ax + 1])
                    s1 = _first_at_least(keys, ax * nb + a1 + 1, s0, column[ax + 1])
                    for s in range(s0, s1):
                        c = order[s]
                        dx = cx[c] - px
                        dy = cy[c] - py
                        dd = dx * dx + dy * dy
                        if dd > worst or owner[c] == i:
                            continue
                        if cnt == k and dd == worst and c > lj[k - 1]:
                            continue
                        # insertion: shift the farther ones (or equal ones of higher index)
                        p = cnt if cnt < k else k - 1
                        while p > 0 and (ld[p - 1] > dd or (ld[p - 1] == dd and lj[p - 1] > c)):
                            ld[p] = ld[p - 1]
                            lj[p] = lj[p - 1]
                            p -= 1
                        ld[p] = dd
                        lj[p] = c
                        if cnt < k:
                            cnt += 1
                        if cnt == k:
                            worst = ld[k - 1]
        count[i] = cnt
        for q in range(cnt):
            j[i, q] = lj[q]
            d2[i, q] = ld[q]
    return j, d2, count
