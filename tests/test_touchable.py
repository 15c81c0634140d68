"""Only the items a robot can touch are in the physics, and a pick brings in what it opens."""

import math

import numpy as np
import pytest

from epuck_swarm.backends.continuous import ContinuousBackend
from epuck_swarm.backends.touchable import Touchable
from epuck_swarm.contract import Action, Kind
from epuck_swarm.runspec import RunSpec
from epuck_swarm.stress import TickCheck, overlap
from epuck_swarm.trial import Trial
from tests.helpers import engine, hand_world, place


def walled_pocket():
    """A 12 x 12 lattice: a ring of items round the free cells (5..6, 5..6), items beyond.

    Cells x <= 2 are free (where the robots start); columns 3..9 are items except the pocket.
    """
    items = np.zeros((12, 12), dtype=np.int8)
    items[3:10, :] = 1
    items[5:7, 5:7] = 0  # the pocket
    return items


def test_reach_is_the_free_cells_connected_to_the_start():
    items = walled_pocket()
    t = Touchable(items, np.array([[0, 0]]))
    assert t.reach[:3].all()
    assert not t.reach[5:7, 5:7].any()  # walled in
    touchable = t.items(items)
    assert touchable[3].all() and not touchable[4:].any()  # the first column of items only


def test_opening_the_wall_reaches_the_pocket_and_what_surrounds_it():
    items = walled_pocket()
    t = Touchable(items, np.array([[0, 0]]))
    # free (3, 5) and then (4, 5): the second opens the pocket behind it
    items[3, 5] = 0
    opened = set(t.open((3, 5), items))
    assert (4, 5) in opened and (4, 4) in opened and (4, 6) in opened
    items[4, 5] = 0
    opened = set(t.open((4, 5), items))
    assert t.reach[5:7, 5:7].all()
    ring = {(x, y) for x in range(4, 8) for y in range(4, 8) if items[x, y]}
    assert ring <= opened | set(zip(*np.nonzero(t.items(items)), strict=True))
    assert (8, 8) not in opened  # two cells beyond the pocket stays out of reach
    assert t.open((4, 5), items) == []  # reached already: nothing new


def test_a_dense_world_builds_few_shapes_and_a_pick_adds_the_ones_it_exposes():
    items = {(x, y): 1 for x in range(20, 26) for y in range(10, 16)}
    b = ContinuousBackend(hand_world(40, items), engine(), 1, seed=1)
    # of the 6 x 6 block only its rim of 20 items can be touched
    assert len(b.bodies.items) == 20
    place(b, 0, 19.5, 12.5, 0.0)  # facing the block's west face at (20, 12)
    b.sense()
    b.step([Action(heading=0.0, avoid=False, grip=Kind.P)])
    assert b.carried()[0] == Kind.P
    assert 21 * 40 + 12 in b.bodies.items  # the item behind the picked one is in now
    assert 20 * 40 + 12 not in b.bodies.items
    b.world_counts()  # checks every touchable item has a shape and no shape is stale


@pytest.mark.slow
def test_a_crowd_in_a_dense_world_never_enters_an_item_the_physics_left_out():
    spec = RunSpec(
        algorithm="naive",
        backend="continuous",
        size=30,
        density=0.9,
        swarm_density=0.5,
        steps=10**9,
    )
    trial = Trial.build(spec, 4)
    b = trial.backend
    assert len(b.bodies.items) < 0.3 * np.count_nonzero(b.lattice())
    check = b.after_tick = TickCheck(b)  # overlaps against every item of the lattice
    for _ in range(120):
        trial.step()
    assert check.tunnelled == 0 and check.escaped == 0
    assert check.worst < 0.1
    trial.check_items()
    assert sum(b.ledger.delivered.values()) + sum(b.ledger.carried.values()) > 0
    assert math.isfinite(overlap(b)[0])
