"""The backend mechanics both bodies share: delivery, put-down and the destroyed-robot masks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from epuck_swarm.backends import mechanics
from epuck_swarm.backends.grid import GridBackend
from epuck_swarm.backends.mechanics import (
    EDGE_EPS,
    NO_BROADCASTS,
    Broadcasts,
    bodies_block,
    collect_broadcasts,
    deliver,
    mask_actions,
    mask_perceptions,
    put_down_cell,
)
from epuck_swarm.config import Engine
from epuck_swarm.contract import STOP, Action, Kind, Message
from epuck_swarm.testing import perceive
from epuck_swarm.world import Sink
from tests.helpers import hand_world

SAY = Action(heading=None, broadcast="hi")


def sent(*rows) -> Broadcasts:
    """Broadcasts from ``(sender, x, y, payload)`` rows."""
    s, x, y, p = zip(*rows, strict=True)
    return Broadcasts(np.array(s), np.array(x, dtype=float), np.array(y, dtype=float), p)


# --------------------------------------------------------------------- collect and deliver
def test_collect_takes_every_non_none_payload_with_the_position_now():
    actions = [SAY, STOP, Action(heading=0.0, broadcast=0), Action(heading=None, broadcast="")]
    b = collect_broadcasts(actions, np.array([1.0, 2.0, 3.0, 4.0]), np.array([5.0, 6, 7, 8]))
    assert b.senders.tolist() == [0, 2, 3] and b.payloads == ("hi", 0, "")
    assert b.x.tolist() == [1.0, 3.0, 4.0] and b.y.tolist() == [5.0, 7.0, 8.0]
    assert collect_broadcasts([STOP, STOP], np.zeros(2), np.zeros(2)) is NO_BROADCASTS


def test_delivery_is_inclusive_at_the_radius_and_never_to_the_sender():
    x = np.array([0.0, 3.0, 5.0 + EDGE_EPS / 2, 5.0 + 1e-6, -4.0])
    y = np.zeros(5)
    inbox = deliver(sent((0, 0.0, 0.0, "a")), x, y, np.zeros(5), radius=5.0)
    assert [len(m) for m in inbox] == [0, 1, 1, 0, 1]
    assert inbox[1] == (Message("a", -math.pi, 3.0),)  # the sender is to the west
    assert inbox[4][0].bearing == 0.0 and inbox[4][0].distance == 4.0
    assert all(type(m) is tuple for m in inbox)  # ready to be Perception.messages


def test_delivery_measures_from_where_the_sender_sent_and_the_receiver_is_now():
    # robot 0 sent from (0, 0) and has moved to (9, 9) since; robot 1 faces north at (0, 3)
    x, y, heading = np.array([9.0, 0.0]), np.array([9.0, 3.0]), np.array([0.0, math.pi / 2])
    inbox = deliver(sent((0, 0.0, 0.0, "p")), x, y, heading, radius=5.0)
    assert inbox[0] == ()
    (m,) = inbox[1]
    assert m.distance == 3.0 and m.bearing == pytest.approx(-math.pi)
    assert -math.pi <= m.bearing < math.pi  # folded into [-pi, pi)


def test_destroyed_robots_hear_nothing_and_messages_come_in_sender_order():
    x = np.array([0.0, 1.0, 2.0, 3.0])
    b = sent((0, 0.0, 0.0, "zero"), (2, 2.0, 0.0, "two"), (3, 3.0, 0.0, "three"))
    inbox = deliver(b, x, np.zeros(4), np.zeros(4), 5.0, np.array([False, False, True, False]))
    assert [m.payload for m in inbox[1]] == ["zero", "two", "three"]
    assert [m.payload for m in inbox[0]] == ["two", "three"]
    assert inbox[2] == () and [m.payload for m in inbox[3]] == ["zero", "two"]


def test_no_broadcasts_no_messages():
    assert deliver(NO_BROADCASTS, np.zeros(3), np.zeros(3), np.zeros(3), 5.0) == [(), (), ()]


def _reference(b: Broadcasts, x, y, heading, radius):
    """The continuous backend's delivery before the shared one (``_deliver``), per sender."""
    inbox = [[] for _ in range(x.size)]
    for sx, sy, s, payload in zip(b.x, b.y, b.senders.tolist(), b.payloads, strict=True):
        dx, dy = sx - x, sy - y
        dist = np.hypot(dx, dy)
        bearing = (np.arctan2(dy, dx) - heading + math.pi) % (2 * math.pi) - math.pi
        for r in np.flatnonzero(dist <= radius + EDGE_EPS).tolist():
            if r != s:
                inbox[r].append(Message(payload, float(bearing[r]), float(dist[r])))
    return [tuple(m) for m in inbox]


@pytest.mark.parametrize("dense", [0, 1 << 20], ids=["k-d tree", "all pairs"])
@pytest.mark.parametrize("lattice", [False, True], ids=["anywhere", "cell centres"])
def test_delivery_is_the_continuous_backends_own_bit_for_bit(monkeypatch, dense, lattice):
    """Both ways of finding the pairs give the old delivery's messages exactly.

    On cell centres many pairs are exactly at the radius (3-4-5 triangles): inclusive both ways.
    """
    monkeypatch.setattr(mechanics, "_DENSE_PAIRS", dense)
    rng = np.random.default_rng(4)
    n = 300
    x, y = rng.uniform(0, 30, n), rng.uniform(0, 30, n)
    if lattice:
        x, y = np.floor(x) + 0.5, np.floor(y) + 0.5
    heading = rng.uniform(-math.pi, math.pi, n)
    senders = np.sort(rng.choice(n, 80, replace=False))
    sx, sy = x[senders] + 0.0, y[senders] + 0.0
    if not lattice:
        sx, sy = sx + 0.3, sy - 0.2  # they moved since they sent
    b = Broadcasts(senders, sx, sy, tuple(senders.tolist()))
    got = deliver(b, x, y, heading, 5.0)
    assert got == _reference(b, x, y, heading, 5.0)
    if lattice:
        assert any(m.distance == 5.0 for inbox in got for m in inbox)


# --------------------------------------------------------------------- put-down
EMPTY = np.zeros((10, 10), dtype=np.int8)


def test_put_down_ties_go_to_the_smaller_x_then_y():
    # from a cell centre the four orthogonal neighbours are equally near: (4, 5) has the least x
    assert put_down_cell((5.5, 5.5), EMPTY) == (5, 5)  # nothing there: its own cell
    body = np.zeros_like(EMPTY)
    body[5, 5] = 1
    assert put_down_cell((5.5, 5.5), EMPTY, occupied=body) == (4, 5)
    body[4, 5] = 1
    assert put_down_cell((5.5, 5.5), EMPTY, occupied=body) == (5, 4)  # x 5: y 4 before 6
    # from a cell corner the four cells around it tie: the least x, then the least y
    assert put_down_cell((5.0, 5.0), EMPTY) == (4, 4)


def test_put_down_nearest_point_not_nearest_cell_index():
    assert put_down_cell((5.9, 5.5), EMPTY, occupied=_one_at(5, 5)) == (6, 5)
    assert put_down_cell((5.5, 5.1), EMPTY, occupied=_one_at(5, 5)) == (5, 4)


def _one_at(x, y):
    m = np.zeros_like(EMPTY)
    m[x, y] = 1
    return m


def test_put_down_skips_items_sinks_and_the_lattice_edge():
    items = EMPTY.copy()
    items[0, 0] = Kind.P
    sink = Sink(Kind.P, 0, 1, 2, 2)  # cells x 0..1, y 1
    # at the corner: (0, 0) holds an item, (0, 1) and (1, 1) are sink cells, (-1, *) is off
    assert put_down_cell((0.5, 0.5), items, [sink]) == (1, 0)
    cell = put_down_cell((9.5, 9.5), items, occupied=_one_at(9, 9))
    assert cell == (8, 9)  # (10, 9) is off the lattice


def test_put_down_with_nothing_free_within_reach_is_none():
    full = np.ones_like(EMPTY)
    full[0, 0] = 0
    assert put_down_cell((5.5, 5.5), full) is None  # (0, 0) is 5 cells off: beyond reach 3
    assert put_down_cell((3.5, 3.5), full) == (0, 0)  # 3 cells off: in reach
    assert put_down_cell((3.5, 3.5), full, reach=2) is None
    assert put_down_cell((5.5, 5.5), EMPTY, occupied=lambda x, y: True) is None


def test_a_predicate_is_asked_nearest_first_only_until_one_is_free():
    asked = []

    def taken(x, y):
        asked.append((x, y))
        return len(asked) < 3

    assert put_down_cell((5.5, 5.5), EMPTY, occupied=taken) == (5, 4)
    assert asked == [(5, 5), (4, 5), (5, 4)]


def test_bodies_block_by_their_reach_from_the_item_square():
    blocked = bodies_block(np.array([[5.5, 5.5]]), np.array([0.51]), half=0.25)
    assert blocked(5, 5) and not blocked(6, 5)  # the next square's face is 0.75 away
    near = bodies_block(np.array([[5.5, 5.5]]), np.array([0.8]), half=0.25)
    assert near(6, 5) and not near(6, 6)  # the diagonal square's corner is 1.06 away


def test_the_grid_puts_a_lost_item_down_by_the_shared_rule():
    b = GridBackend(hand_world(20, {(10, 10): Kind.P}), Engine(), 2, seed=0)
    b.place(np.array([(9, 10), (8, 10)]), [0, 0])  # a robot on the tie-winner (8, 10)
    b.step([Action(heading=None, grip=Kind.P), STOP])
    assert b.carried()[0] == Kind.P
    b.disable([0])
    # distance 1: (8, 10) a robot, (9, 9) before (9, 11) before (10, 10)
    assert b.lattice()[9, 9] == Kind.P and b.carried()[0] == 0
    b.ledger.check(b.world_counts())


# --------------------------------------------------------------------- destroyed robots
def test_masks_replace_only_the_destroyed_and_pass_through_otherwise():
    p = perceive()
    ps = [p, p, p]
    acts = [SAY, SAY, SAY]
    none = np.zeros(3, dtype=bool)
    assert mask_perceptions(ps, none) is ps and mask_actions(acts, none) is acts
    one = np.array([False, True, False])
    assert mask_perceptions(ps, one) == [p, None, p]
    assert mask_actions(acts, one) == [SAY, STOP, SAY]
