"""The grid's per-step sensing, compiled with numba: one pass over the swarm per question.

A grid robot's senses are a fixed neighbourhood of cells read through precomputed tables
(:mod:`.grid_tables`): eight directional scans, a window of camera cells with their sight
lines, and table lookups of readings. At a few hundred robots the numpy form of these gathers
costs its call overheads more than its arithmetic, so each question is one loop here, over the
robots and their cells, with integer arithmetic and table lookups only: the results are the
numpy form's, bit for bit. ``cache=True`` keeps the compiled code in ``__pycache__``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..compiled import hypot, wrap

#: Codes a camera reports (P, NP, ROBOT): the lowest and highest.
_SEEN_LO, _SEEN_HI = 1, 3
#: A robot's code on the lattice (Kind.ROBOT).
_ROBOT = 3


@njit(cache=True, nogil=True)
def scan(flat, loc, ray_offsets):  # pragma: no cover
    """The eight directional scans of every robot at flat cell ``loc``.

    Returns:
        ``(n, 8)`` steps to the first occupied cell (1-based, 0 = none within the scan),
        ``(n, 8)`` that cell's code (0 = none) and ``(n, 8)`` the adjacent cell's code.
    """
    n = loc.shape[0]
    dirs, length = ray_offsets.shape
    steps = np.zeros((n, dirs), dtype=np.int64)
    hit = np.zeros((n, dirs), dtype=np.int8)
    first = np.zeros((n, dirs), dtype=np.int8)
    for i in range(n):
        for q in range(dirs):
            first[i, q] = flat[loc[i] + ray_offsets[q, 0]]
            for s in range(length):
                c = flat[loc[i] + ray_offsets[q, s]]
                if c != 0:
                    steps[i, q] = s + 1
                    hit[i, q] = c
                    break
    return steps, hit, first


@njit(cache=True, nogil=True)
def changed(
    flat,
    loc,
    h,
    carry,
    force,
    ray_offsets,
    camera_offsets,
    prev_loc,
    prev_h,
    prev_carry,
    prev_rays,
    prev_win,
):  # pragma: no cover
    """Which robots' neighbourhood, cell, heading or load changed since the last call.

    A robot also counts as changed where ``force`` is set. The ``prev_*`` arrays are this
    call's state afterwards (updated in place): ``prev_rays`` ``(n, 8 * steps)`` and
    ``prev_win`` ``(n, m)`` the scanned and the camera cells' codes.
    """
    n = loc.shape[0]
    dirs, length = ray_offsets.shape
    m = camera_offsets.shape[0]
    out = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        ch = force[i] or loc[i] != prev_loc[i] or h[i] != prev_h[i] or carry[i] != prev_carry[i]
        for q in range(dirs):
            for s in range(length):
                c = flat[loc[i] + ray_offsets[q, s]]
                if c != prev_rays[i, q * length + s]:
                    prev_rays[i, q * length + s] = c
                    ch = True
        for j in range(m):
            c = flat[loc[i] + camera_offsets[j]]
            if c != prev_win[i, j]:
                prev_win[i, j] = c
                ch = True
        prev_loc[i] = loc[i]
        prev_h[i] = h[i]
        prev_carry[i] = carry[i]
        out[i] = ch
    return out


@njit(cache=True, nogil=True)
def readings(
    flat,
    loc,
    h,
    steps,
    hit,
    first,
    sensor_directions,
    proximity_reading,
    kind_weights,
    loadable_bit,
    camera_offsets,
    sight_start,
    sight_cells,
    camera_fov,
    n_camera_kinds,
):  # pragma: no cover
    """The distance sensors, gripper reach and camera of the robots given (rows of ``loc``).

    Distance sensor j reads the scan along absolute direction ``(h + sensor_directions[j])
    % 8``; its kind is that scan's hit where the reading is above 0. A camera cell is seen
    when it holds P, NP or a robot, lies in the field of view at the heading, and no cell on
    its sight line (``sight_cells[sight_start[j]:sight_start[j + 1]]``) is occupied.

    Returns:
        ``(k, 8)`` readings, ``(k, 8)`` kinds, ``(k,)`` kinds codes (``kinds @
        kind_weights``), ``(k,)`` loadable codes (OR of ``loadable_bit`` of the 8
        neighbours), the camera's detection codes ``(h * m + j) * n_camera_kinds + code - 1``
        of all rows in row order, and ``(k,)`` each row's count of them.
    """
    k = loc.shape[0]
    dirs = sensor_directions.shape[0]
    m = camera_offsets.shape[0]
    prox = np.zeros((k, dirs))
    kinds = np.zeros((k, dirs), dtype=np.int64)
    code = np.zeros(k, dtype=np.int64)
    lcode = np.zeros(k, dtype=np.int64)
    cam = np.empty(k * m, dtype=np.int64)
    count = np.zeros(k, dtype=np.int64)
    win = np.empty(m, dtype=np.int8)
    used = 0
    for r in range(k):
        for j in range(dirs):
            d = (h[r] + sensor_directions[j]) % first.shape[1]
            v = proximity_reading[d, steps[r, d]]
            prox[r, j] = v
            if v > 0:
                kinds[r, j] = hit[r, d]
            code[r] += kinds[r, j] * kind_weights[j]
        bits = 0
        for q in range(first.shape[1]):
            bits |= loadable_bit[first[r, q]]
        lcode[r] = bits
        for j in range(m):
            win[j] = flat[loc[r] + camera_offsets[j]]
        for j in range(m):
            c = win[j]
            if c < _SEEN_LO or c > _SEEN_HI or not camera_fov[h[r], j]:
                continue
            hidden = False
            for a in range(sight_start[j], sight_start[j + 1]):
                if win[sight_cells[a]] != 0:
                    hidden = True
                    break
            if not hidden:
                cam[used] = (h[r] * m + j) * n_camera_kinds + (c - 1)
                used += 1
                count[r] += 1
    return prox, kinds, code, lcode, cam[:used], count


@njit(cache=True, nogil=True)
def _wrap(a):  # pragma: no cover
    """:func:`epuck_swarm.angles.wrap` (the same formula, so the same bits)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True, nogil=True)
def _solid(code):  # pragma: no cover
    """An item or a wall: what a body cannot squeeze past at a corner (robots move on)."""
    return code != 0 and code != _ROBOT


@njit(cache=True, nogil=True)
def attractors(
    theta,
    steps,
    first,
    dir_angles,
    clarity_reading,
    half,
    edge_eps,
    avoid_weight,
    tie_break,
    skip_blocked,
    cut_corners,
    blocked_penalty,
):  # pragma: no cover
    """The local attractor (a direction 0..7) of each avoiding robot (algorithms.md §3).

    ``d_q = lambda kappa_q + (1 - lambda) iota_q + tie_break |offset_q|`` over the
    directions within ``half`` of the global attractor ``theta`` (the nearest direction at
    least), ``blocked_penalty`` added to an occupied neighbour (and, unless
    ``cut_corners``, a diagonal whose two sides are solid) when ``skip_blocked``; the
    lowest wins, the first of equals.
    """
    k = theta.shape[0]
    dirs = dir_angles.shape[0]
    out = np.empty(k, dtype=np.int64)
    offset = np.empty(dirs)
    for r in range(k):
        nearest = 0
        for q in range(dirs):
            offset[q] = abs(_wrap(dir_angles[q] - theta[r]))
            if offset[q] < offset[nearest]:
                nearest = q
        best, best_d = 0, math.inf
        for q in range(dirs):
            if not (offset[q] <= half + edge_eps or q == nearest):
                continue
            clarity = clarity_reading[q, steps[r, q]]
            d = avoid_weight * clarity + (1 - avoid_weight) * min(offset[q] / half, 1.0)
            d += tie_break * offset[q]
            if skip_blocked:
                blocked = first[r, q] != 0
                if not cut_corners and q % 2 == 1:
                    left, right = first[r, (q - 1) % dirs], first[r, (q + 1) % dirs]
                    blocked = blocked or (_solid(left) and _solid(right))
                if blocked:
                    d += blocked_penalty
            if d < best_d:
                best, best_d = q, d
        out[r] = best
    return out


@njit(cache=True, nogil=True)
def resolve(flat, loc, h, idx, q, target, priority):  # pragma: no cover
    """Carry out the moves of robots ``idx`` (direction ``q``, to flat cell ``target``).

    Rounds: every waiting robot whose target is free claims it, and of several claimants of
    one cell the lowest ``priority`` wins; a claimant that lost drops out, a robot whose
    target was taken waits for the next round. ``flat``, ``loc`` and ``h`` change in place.

    Returns:
        The robots that moved, round by round and by target cell within a round, with their
        moves (flat offsets); each round's count; and the robots still waiting when no
        target was free (their ``idx``, ``target`` and ``q``), for the swaps.
    """
    n = priority.shape[0]
    moved = np.empty(idx.shape[0], dtype=np.int64)
    delta = np.empty(idx.shape[0], dtype=np.int64)
    heading = np.empty(idx.shape[0], dtype=np.int64)
    rounds = np.empty(idx.shape[0], dtype=np.int64)
    n_moved, n_rounds = 0, 0
    while idx.shape[0] > 0:
        free = np.empty(idx.shape[0], dtype=np.bool_)
        for a in range(idx.shape[0]):
            free[a] = flat[target[a]] == 0
        cand = np.flatnonzero(free)
        if cand.shape[0] == 0:
            break
        key = np.empty(cand.shape[0], dtype=np.int64)
        for a in range(cand.shape[0]):
            key[a] = target[cand[a]] * n + priority[idx[cand[a]]]
        order = np.argsort(key)
        start = n_moved
        last = -1
        for a in order:
            c = cand[a]
            if target[c] == last:
                continue  # a lower priority took this cell
            last = target[c]
            moved[n_moved] = idx[c]
            delta[n_moved] = target[c] - loc[idx[c]]
            heading[n_moved] = q[c]
            n_moved += 1
        for a in range(start, n_moved):
            flat[loc[moved[a]]] = 0
        for a in range(start, n_moved):
            i = moved[a]
            loc[i] += delta[a]
            flat[loc[i]] = _ROBOT
            h[i] = heading[a]
        rounds[n_rounds] = n_moved - start
        n_rounds += 1
        wait = ~free
        idx, target, q = idx[wait], target[wait], q[wait]
    return moved[:n_moved], delta[:n_moved], rounds[:n_rounds], idx, target, q


@njit(cache=True, nogil=True)
def swap_pairs(loc, idx, target, q, priority, n_dir):  # pragma: no cover
    """The pairs of blocked robots that trade cells (:meth:`.GridBackend._swap`).

    Robot ``idx[a]`` wants cell ``target[a]`` (direction ``q[a]``); where a blocked robot
    holds that cell and wants to move within 45 degrees of the way back to ``idx[a]``, the
    two trade. Pairs are taken in ascending ``priority`` of the first robot (the first of
    equals by position), each robot in one pair at most.

    Returns:
        The first robots, the second robots and the first robots' directions.
    """
    n = loc.shape[0]
    want = np.full(n, -1, dtype=np.int64)
    for a in range(idx.shape[0]):
        want[idx[a]] = q[a]
    order = np.argsort(loc)
    sorted_loc = loc[order]
    first = np.empty(idx.shape[0], dtype=np.int64)
    second = np.empty(idx.shape[0], dtype=np.int64)
    qa = np.empty(idx.shape[0], dtype=np.int64)
    k = 0
    for a in range(idx.shape[0]):
        w = np.searchsorted(sorted_loc, target[a])
        if w >= n or sorted_loc[w] != target[a]:
            continue
        j = order[w]
        if want[j] < 0:
            continue
        turn = (want[j] - (q[a] + n_dir // 2) % n_dir) % n_dir
        if turn <= 1 or turn == n_dir - 1:
            first[k], second[k], qa[k] = idx[a], j, q[a]
            k += 1
    rank = np.argsort(priority[first[:k]], kind="mergesort")
    used = np.zeros(n, dtype=np.bool_)
    si = np.empty(k, dtype=np.int64)
    sj = np.empty(k, dtype=np.int64)
    sq = np.empty(k, dtype=np.int64)
    m = 0
    for r in rank:
        i, j = first[r], second[r]
        if used[i] or used[j]:
            continue
        used[i] = used[j] = True
        si[m], sj[m], sq[m] = i, j, qa[r]
        m += 1
    return si[:m], sj[:m], sq[:m]


@njit(cache=True, nogil=True)
def swarm_rows(
    codes,
    counts,
    det_kind,
    det_bearing,
    det_distance,
    loc,
    h,
    width,
    pad,
    centres,
    zones,
    cam_kind,
    cam_bearing,
    cam_distance,
    beacons,
):  # pragma: no cover
    """The camera rows and the sink beacons of every robot, for the swarm path's Senses.

    The camera's detection codes (``readings``) become padded rows of kind, bearing and
    distance; each beacon is computed as ``PerceptionBuilder._beacon_pairs`` computes it in
    Python, with the same operations (``epuck_swarm.compiled``), so it has the same bits.
    """
    n = loc.shape[0]
    used = 0
    for i in range(n):
        for q in range(counts[i]):
            c = codes[used + q]
            cam_kind[i, q] = det_kind[c]
            cam_bearing[i, q] = det_bearing[c]
            cam_distance[i, q] = det_distance[c]
        used += counts[i]
        x = loc[i] // width - pad
        y = loc[i] % width - pad
        theta = h[i] * (math.pi / 4)
        for s in range(2):
            dx = centres[s, 0] - (x + 0.5)
            dy = centres[s, 1] - (y + 0.5)
            beacons[i, s, 0] = wrap(math.atan2(dy, dx) - theta)
            beacons[i, s, 1] = hypot(dx, dy)
            inside = zones[s, 0] <= x <= zones[s, 1] and zones[s, 2] <= y <= zones[s, 3]
            beacons[i, s, 2] = 1.0 if inside else 0.0


@njit(cache=True, nogil=True)
def cells(loc, width, pad):  # pragma: no cover
    """``(n, 2)`` arena cells (x, y) of flat padded-grid indices ``loc`` (``GridTables.cells``)."""
    n = loc.shape[0]
    out = np.empty((n, 2), dtype=np.int64)
    for i in range(n):
        out[i, 0] = loc[i] // width - pad
        out[i, 1] = loc[i] % width - pad
    return out


@njit(cache=True, nogil=True)
def poses(loc, width, pad, h, angles):  # pragma: no cover
    """``(n, 3)`` cell centres and headings (rad) of the robots at ``loc`` facing ``h``."""
    n = loc.shape[0]
    out = np.empty((n, 3))
    for i in range(n):
        out[i, 0] = float(loc[i] // width - pad) + 0.5
        out[i, 1] = float(loc[i] % width - pad) + 0.5
        out[i, 2] = angles[h[i]]
    return out
