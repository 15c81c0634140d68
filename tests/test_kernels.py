"""The compiled ray kernels against geometry computed another way, ray by ray.

``march_lattice`` walks the lattice cell by cell and stops at the first item square; the
reference here tests every item square of the lattice against the ray with the slab method
and keeps the nearest. ``circles_first`` keeps the nearest of each robot's neighbour circles;
the reference solves the ray-circle quadratic for every pair.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from epuck_swarm.backends import kernels
from epuck_swarm.backends.clearance import _circles_first
from epuck_swarm.backends.kernels import march_lattice
from epuck_swarm.backends.scene import Scene


def _square_entry(ox, oy, ux, uy, cx, cy, half):
    """Distance along the ray to where it enters the square, or None if it misses it."""
    lo, hi = -math.inf, math.inf
    for o, u, c in ((ox, ux, cx), (oy, uy, cy)):
        if u == 0:
            if abs(o - c) > half:
                return None
            continue
        a, b = (c - half - o) / u, (c + half - o) / u
        lo, hi = max(lo, min(a, b)), min(hi, max(a, b))
    if lo > hi or hi < 0:
        return None
    return max(lo, 0.0)


@pytest.mark.parametrize("density", [0.05, 0.3, 0.9])
def test_march_finds_the_nearest_item_square(density):
    rng = np.random.default_rng(7)
    size, half = 12, 0.25
    lattice = (rng.random((size, size)) < density).astype(np.int8)
    n = 400
    ox, oy = rng.uniform(0, size, n), rng.uniform(0, size, n)
    angle = rng.uniform(-math.pi, math.pi, n)
    dx, dy = np.cos(angle), np.sin(angle)
    dx[:20], dy[:20] = 0.0, 1.0  # along the lattice lines too
    dx[20:40], dy[20:40] = -1.0, 0.0
    t_max = rng.uniform(0.5, 8.0, n)
    t, cell = march_lattice(lattice, ox, oy, dx, dy, t_max, half)
    items = np.argwhere(lattice)
    for r in range(n):
        best, best_cell = math.inf, -1
        for x, y in items.tolist():
            e = _square_entry(ox[r], oy[r], dx[r], dy[r], x + 0.5, y + 0.5, half)
            if e is not None and e <= t_max[r] and e < best:
                best, best_cell = e, x * size + y
        assert t[r] == pytest.approx(best, abs=1e-9), r
        if math.isfinite(best):
            assert cell[r] == best_cell, r
        else:
            assert cell[r] == -1


def test_march_with_no_rays_and_out_of_range():
    lattice = np.ones((4, 4), dtype=np.int8)
    t, cell = march_lattice(lattice, np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0), 1.0, 0.25)
    assert t.shape == cell.shape == (0,)
    # a ray outside the arena pointing away never enters it
    t, cell = march_lattice(
        lattice, np.array([-2.0]), np.array([1.5]), np.array([-1.0]), np.array([0.0]), 10.0, 0.25
    )
    assert t[0] == math.inf and cell[0] == -1


def test_circles_first_is_the_nearest_circle_along_each_ray():
    rng = np.random.default_rng(11)
    n, m, k = 30, 90, 7
    circles = np.column_stack(
        [rng.uniform(0, 10, m), rng.uniform(0, 10, m), rng.choice([0.5, 0.25], m)]
    )
    scene = Scene(
        np.zeros((10, 10), dtype=np.int8),
        0.25,
        circles[:n, 0],
        circles[:n, 1],
        np.zeros(n),
        0.5,
        circles,
        np.arange(m) % n,
    )
    j, ok = scene.near(4.0)
    angle = rng.uniform(-math.pi, math.pi, (n, k))
    ux, uy = np.cos(angle), np.sin(angle)
    inflate = 0.1
    t, arg = _circles_first(scene, j, ok, ux, uy, inflate)
    for i in range(n):
        for a in range(k):
            best, best_col = math.inf, 0
            for col in range(j.shape[1]):
                if not ok[i, col]:
                    continue
                cx, cy, cr = circles[j[i, col]]
                fx, fy = cx - scene.x[i], cy - scene.y[i]
                along = fx * ux[i, a] + fy * uy[i, a]
                # |f - s u|^2 = R^2: s = along -+ sqrt(along^2 - |f|^2 + R^2)
                disc = along * along - (fx * fx + fy * fy) + (cr + inflate) ** 2
                if along <= 0 or disc < 0:
                    continue
                s = max(along - math.sqrt(disc), 0.0)
                if s < best:
                    best, best_col = s, col
            assert t[i, a] == pytest.approx(best, abs=1e-9)
            if math.isfinite(best):
                assert arg[i, a] == best_col


def test_kernels_compile_without_fast_math():
    # Bit-for-bit results across machines need IEEE arithmetic: no fast-math flags.
    for f in (kernels.march, kernels.circles_first):
        assert not f.targetoptions.get("fastmath", False)


@pytest.mark.parametrize("crowd", [False, True])
def test_neighbours_are_the_nearest_circles_within_reach(crowd):
    rng = np.random.default_rng(3)
    size, n, reach, k = 200, 120, 7.0, 16
    spread = 8.0 if crowd else size  # a crowd: more than k circles within reach
    xy = rng.uniform(0, spread, (n, 2))
    carried = rng.choice(n, 30, replace=False)
    cx = np.concatenate([xy[:, 0], xy[carried, 0] + 0.75])
    cy = np.concatenate([xy[:, 1], xy[carried, 1]])
    owner = np.concatenate([np.arange(n), carried])
    j, d2, count = kernels.neighbours(cx, cy, owner, n, k, reach, float(size))
    for i in range(n):
        d = (cx - cx[i]) ** 2 + (cy - cy[i]) ** 2
        others = [c for c in np.argsort(d, kind="stable").tolist() if owner[c] != i]
        want = [c for c in others if d[c] <= reach * reach][:k]
        assert count[i] == len(want)
        assert j[i, : count[i]].tolist() == want
        assert np.allclose(d2[i, : count[i]], d[want])
    assert crowd == bool((count == k).any())


@pytest.mark.parametrize("full", [True, False])
def test_circles_along_tests_only_the_rays_a_circle_can_meet(full):
    # The windowed search finds exactly what testing every ray against every circle finds.
    from epuck_swarm.backends.rays import circles_along

    rng = np.random.default_rng(5)
    m, k = 40, 72 if full else 9
    cx, cy = rng.uniform(0, 12, m), rng.uniform(0, 12, m)
    cr = rng.choice([0.5, 0.25], m)
    x, y = 6.0, 6.0
    d2 = (cx - x) ** 2 + (cy - y) ** 2
    nj = np.argsort(d2, kind="stable")
    nd2 = d2[nj]
    include = rng.random(m) < 0.8
    for base in rng.uniform(-math.pi, math.pi, 20):
        step = 2 * math.pi / k if full else math.pi / (k - 1)
        a = base + step * np.arange(k)
        ux, uy = np.cos(a), np.sin(a)
        got_t, got_c = np.empty(k), np.empty(k, dtype=np.int64)
        want_t, want_c = np.empty(k), np.empty(k, dtype=np.int64)
        args = (cx, cy, cr, nj, nd2, m, 36.0, 0.5, include, True)
        circles_along(x, y, base, step, full, ux, uy, *args, got_t, got_c)
        circles_along(x, y, base, 0.0, False, ux, uy, *args, want_t, want_c)
        assert np.array_equal(got_t, want_t) and np.array_equal(got_c, want_c)
        assert np.isfinite(got_t).any()


@pytest.mark.parametrize("occluder", [0.5, 0.25])
@pytest.mark.parametrize("full", [True, False])
def test_the_camera_sweep_meets_what_marching_each_ray_meets(occluder, full):
    # camera_hits takes the cells nearest first instead of walking each ray; the first item
    # of every ray must be the one the lattice march finds.
    from epuck_swarm.backends.camera import camera_bearings, camera_hits, sweep_offsets
    from epuck_swarm.backends.rays import Rays

    rng = np.random.default_rng(13)
    size, tmax = 16, 5.35
    rays = Rays.at(camera_bearings(72, 2 * math.pi if full else 2.0))
    off = sweep_offsets(tmax, occluder)
    n = rays.cos.size
    for density in (0.05, 0.3, 0.8):
        lattice = (rng.random((size, size)) < density).astype(np.int8)
        free = np.argwhere(lattice == 0)
        for cell in free[rng.choice(len(free), 20)]:
            x, y = cell + rng.uniform(0.05, 0.95, 2)
            th = rng.uniform(-10, 10)
            a = th + np.arctan2(rays.sin, rays.cos)
            ux, uy = np.cos(a), np.sin(a)
            hit = np.empty(n, dtype=np.int64)
            none, no_index = np.zeros(0), np.zeros(0, dtype=np.int64)
            camera_hits(
                lattice.ravel(),
                size,
                occluder,
                x,
                y,
                a[0],
                rays.step,
                rays.full,
                ux,
                uy,
                none,
                none,
                none,
                no_index,
                none,
                0,
                0.0,
                tmax,
                *off,
                hit,
            )
            t, want = march_lattice(lattice, np.full(n, x), np.full(n, y), ux, uy, tmax, occluder)
            assert hit.tolist() == want.tolist()
