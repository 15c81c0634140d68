"""The accessible environment on hand-made worlds, and its cost at Lambda = 500."""

from __future__ import annotations

import math
import time

import numpy as np
from epuck_swarm.worlds import generate
from epuck_swarm.worlds.accessible import accessible

from epuck_swarm.contract import Kind
from epuck_swarm.world import nest_layout

SIZE = 20


def blank(size: int = SIZE):
    sinks, _ = nest_layout(size)
    return np.zeros((size, size), dtype=np.int8), sinks


def test_empty_world_everything_reachable_ratio_nan():
    items, sinks = blank()
    acc = accessible(items, sinks)
    assert acc.region.all()
    assert (acc.P, acc.NP) == (0, 0)
    assert math.isnan(acc.ratio)


def test_a_wall_hides_what_lies_behind_it():
    items, sinks = blank()
    items[:, 10] = Kind.NP  # a full-width NP wall along row y = 10
    items[3, 15] = Kind.P  # behind the wall
    items[5, 5] = Kind.P  # in front of it
    items[7, 4] = Kind.NP
    acc = accessible(items, sinks)
    assert acc.region[:, :10].sum() == SIZE * 10 - 2  # rows 0-9 minus the two loose items
    assert not acc.region[:, 11:].any()
    assert (acc.P, acc.NP) == (1, SIZE + 1)
    assert acc.ratio == 1 / (SIZE + 2)


def test_diagonal_gaps_are_passable_with_eight_neighbours():
    items, sinks = blank()
    for x in range(SIZE):  # an anti-diagonal line of NP: x + y = 19
        items[x, SIZE - 1 - x] = Kind.NP
    items[18, 18] = Kind.P  # beyond the line, reachable through diagonal gaps
    acc = accessible(items, sinks)
    assert acc.region[19, 19]
    assert (acc.P, acc.NP) == (1, SIZE)


def test_a_ring_encloses_its_centre():
    items, sinks = blank()
    items[4:7, 12:15] = Kind.NP  # a 3 x 3 block ...
    items[5, 13] = Kind.P  # ... with a P item at its heart: 8 NP border it, P is hidden
    acc = accessible(items, sinks)
    assert (acc.P, acc.NP) == (0, 8)
    assert acc.ratio == 0.0
    items[5, 13] = Kind.NOTHING  # an empty pocket is not reachable either
    assert not accessible(items, sinks).region[5, 13]


def test_blocked_sinks_reach_only_their_neighbours():
    items, sinks = blank()
    items[:, :] = Kind.NP
    for s in sinks:
        items[s.x0 : s.x1, s.y0 : s.y1] = Kind.NOTHING
    items[sinks[0].x0 - 1, 0] = Kind.P
    acc = accessible(items, sinks)
    width = sum(s.x1 - s.x0 for s in sinks)
    assert acc.region.sum() == width
    # Row 0: one cell each side (one of them P); row 1: width + 2 cells above and diagonal.
    assert (acc.P, acc.NP) == (1, 1 + width + 2)


def test_removing_items_changes_the_ratio():
    items, sinks = blank()
    items[:, 10] = Kind.NP
    items[:, 11] = Kind.P
    assert accessible(items, sinks).ratio == 0.0
    items[10, 10] = Kind.NOTHING  # one gap in the NP wall shows three P items of the row behind
    acc = accessible(items, sinks)
    assert (acc.P, acc.NP) == (3, SIZE - 1)
    assert acc.ratio == 3 / (3 + SIZE - 1)


def test_walled_in_gaussian_centre_starts_inaccessible():
    w = generate("gaussian", 100, 0.9, 0.2, 0)
    acc = accessible(w.items, w.sinks)
    assert w.count(Kind.P) == 1800
    assert acc.P + acc.NP > 0
    assert acc.ratio < 0.05  # r = 0.2 overall


def test_fast_enough_every_200_steps_at_the_largest_size():
    w = generate("uniform", 500, 0.9, 0.33, 0)
    accessible(w.items, w.sinks)
    # CPU time of this process, not the wall clock, which other jobs on the machine stretch:
    # a bound on the check's work (an accidental quadratic search), not a speed figure
    t0 = time.process_time()
    for _ in range(5):
        accessible(w.items, w.sinks)
    per_call = (time.process_time() - t0) / 5
    assert per_call < 0.1  # measured about 6 ms here; 200 steps take far longer
