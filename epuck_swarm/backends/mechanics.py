"""Backend mechanics both bodies share: broadcast delivery, item put-down, destroyed robots.

Each rule here is written once so that the grid and the continuous backend cannot drift
apart: what :class:`~epuck_swarm.contract.Message` promises about delivery, where an item
lost by a destroyed robot goes back on the lattice, and how a destroyed robot's perception
and action are masked. The functions take plain arrays in cells (centres, headings) and know
no backend.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from itertools import chain
from typing import Any, NamedTuple

import numpy as np

from ..angles import wrap_array
from ..contract import STOP, Action, Message, Perception
from ..world import Sink

#: Slack (cells) on every inclusive range limit, so that a distance exactly on a limit that
#: comes out of a rounding error above it (two bodies placed 5 cells apart in metres) is in.
EDGE_EPS = 1e-9

#: Up to this many sender-receiver pairs :func:`deliver` measures them all; beyond, only the
#: pairs a k-d tree finds near: 6 times faster than all pairs at 1,000 robots and 200
#: broadcasts, 20 times at 5,000 and 1,000 (ratios measured on a shared 2-core VM).
_DENSE_PAIRS = 1 << 14

_new_tuple = tuple.__new__  # Message is a NamedTuple: made from its fields in order


class Broadcasts(NamedTuple):
    """One step's broadcasts, each with where its sender's centre was when it sent it.

    Attributes:
        senders: ``(m,)`` int robot ids, ascending.
        x: ``(m,)`` the senders' centres' x (cells) at the moment of broadcasting.
        y: ``(m,)`` likewise y.
        payloads: the ``m`` payloads, carried unread: objects, or on the swarm path an
            ``(m, k)`` array of payload rows (:func:`deliver_arrays`).
    """

    senders: np.ndarray
    x: np.ndarray
    y: np.ndarray
    payloads: tuple[Any, ...] | np.ndarray


#: A step without broadcasts.
NO_BROADCASTS = Broadcasts(np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0), ())


def collect_broadcasts(actions: Sequence[Action], x: np.ndarray, y: np.ndarray) -> Broadcasts:
    """The broadcasts of ``actions`` with their senders' centres now (the moment of sending).

    Call it in ``step`` after the destroyed robots' actions were masked
    (:func:`mask_actions`) and before any motion, so that the positions are where each
    sender stood when it broadcast.

    Args:
        actions: one Action per robot; a ``broadcast`` other than None is sent (a falsy
            payload such as 0 included).
        x: ``(n,)`` every robot's centre's x (cells) before this step's motion.
        y: ``(n,)`` likewise y.
    """
    senders = [i for i, a in enumerate(actions) if a.broadcast is not None]
    if not senders:
        return NO_BROADCASTS
    idx = np.array(senders, dtype=np.int64)
    return Broadcasts(
        idx,
        np.asarray(x, dtype=float)[idx],
        np.asarray(y, dtype=float)[idx],
        tuple(actions[i].broadcast for i in senders),
    )


def deliver(
    broadcasts: Broadcasts,
    x: np.ndarray,
    y: np.ndarray,
    heading: np.ndarray,
    radius: float,
    destroyed: np.ndarray | None = None,
) -> list[tuple[Message, ...]]:
    """Every robot's inbox for this step (contract.Message): index = robot id.

    A broadcast is heard by every other robot not destroyed whose centre is within
    ``radius`` (inclusive, with :data:`EDGE_EPS`) of the sender's centre when it sent it,
    the receiver's centre and heading taken now; never by its sender. A receiver hears its
    messages in the order of ``broadcasts`` (ascending sender id). The bearing is folded
    into [-pi, pi) (``angles.wrap_array``).

    Args:
        broadcasts: last step's broadcasts (:func:`collect_broadcasts`).
        x: ``(n,)`` every robot's centre's x (cells) now.
        y: ``(n,)`` likewise y.
        heading: ``(n,)`` every robot's heading (rad), the bearings' zero.
        radius: ``sensors.comm_radius`` (cells).
        destroyed: ``(n,)`` bool, robots that hear nothing; None: nobody is destroyed.

    Returns:
        ``n`` tuples of :class:`~epuck_swarm.contract.Message`, ``()`` for a robot that
        hears nothing, ready to be a Perception's ``messages``.
    """
    n = np.asarray(x).size
    inbox: list[tuple[Message, ...]] = [()] * n
    heard = hearing(broadcasts, x, y, heading, radius, destroyed)
    if heard is None:
        return inbox
    k, r, bearing, dist = heard
    k = k.tolist()
    payloads = broadcasts.payloads
    messages = [
        _new_tuple(Message, (payloads[j], b, d))
        for j, b, d in zip(k, bearing.tolist(), dist.tolist(), strict=True)
    ]
    receivers, starts = np.unique(r, return_index=True)
    bounds = [*starts.tolist(), len(messages)]
    for a, rec in enumerate(receivers.tolist()):
        inbox[rec] = tuple(messages[bounds[a] : bounds[a + 1]])
    return inbox


def hearing(
    broadcasts: Broadcasts,
    x: np.ndarray,
    y: np.ndarray,
    heading: np.ndarray,
    radius: float,
    destroyed: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """Who hears which broadcast (:func:`deliver`'s rule), as arrays sorted by receiver.

    Returns:
        ``(k, r, bearing, distance)``: broadcast index, receiver, the bearing and distance
        of each hearing, receivers ascending and senders in order within each; None when
        nobody hears anything.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    heading = np.asarray(heading, dtype=float)
    m = broadcasts.senders.size
    if not m or not x.size:
        return None
    k, r = _candidate_pairs(broadcasts, x, y, radius)
    sx, sy = broadcasts.x[k], broadcasts.y[k]
    dx, dy = sx - x[r], sy - y[r]
    dist = np.hypot(dx, dy)
    hears = (dist <= radius + EDGE_EPS) & (broadcasts.senders[k] != r)
    if destroyed is not None:
        hears &= ~np.asarray(destroyed, dtype=bool)[r]
    k, r, dx, dy, dist = k[hears], r[hears], dx[hears], dy[hears], dist[hears]
    if not k.size:
        return None
    a = np.arctan2(dy, dx) - heading[r]
    bearing = wrap_array(a)
    order = np.argsort(r, kind="stable")  # by receiver, in sender order within each
    return k[order], r[order], bearing[order], dist[order]


def deliver_arrays(
    broadcasts: Broadcasts,
    x: np.ndarray,
    y: np.ndarray,
    heading: np.ndarray,
    radius: float,
    destroyed: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`deliver` as arrays (the swarm path): ``(start, bearing, distance, payload)``.

    Robot i hears rows ``start[i]:start[i + 1]``; ``broadcasts.payloads`` is then an
    ``(m, k)`` array of payload rows, and ``payload`` holds each hearing's row.
    """
    n = np.asarray(x).size
    payloads = np.asarray(broadcasts.payloads, dtype=np.float64)
    width = payloads.shape[1] if payloads.ndim == 2 else 0
    heard = hearing(broadcasts, x, y, heading, radius, destroyed)
    if heard is None:
        return np.zeros(n + 1, dtype=np.int64), np.zeros(0), np.zeros(0), np.zeros((0, width))
    k, r, bearing, dist = heard
    start = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(r, minlength=n), out=start[1:])
    return start, bearing, dist, payloads[k]


NO_MESSAGES = (np.zeros(1, dtype=np.int64), np.zeros(0), np.zeros(0), np.zeros((0, 0)))


def _candidate_pairs(
    broadcasts: Broadcasts, x: np.ndarray, y: np.ndarray, radius: float
) -> tuple[np.ndarray, np.ndarray]:
    """(broadcast index, receiver) pairs that may be in range, in broadcast order.

    Every pair when there are few (``m n <= _DENSE_PAIRS``); otherwise the pairs a k-d tree
    of the receivers finds within ``radius`` plus a margin, so that the cost grows with the
    pairs in range, not with ``m n``. :func:`deliver` measures every candidate exactly.
    """
    m, n = broadcasts.senders.size, x.size
    if m * n <= _DENSE_PAIRS:
        return np.repeat(np.arange(m), n), np.tile(np.arange(n), m)
    from scipy.spatial import cKDTree

    near = cKDTree(np.column_stack([x, y])).query_ball_point(
        np.column_stack([broadcasts.x, broadcasts.y]), radius + 4 * EDGE_EPS, return_sorted=True
    )
    counts = np.fromiter(map(len, near), dtype=np.int64, count=m)
    receivers = np.fromiter(chain.from_iterable(near), dtype=np.int64, count=int(counts.sum()))
    return np.repeat(np.arange(m), counts), receivers


# --------------------------------------------------------------------------- item put-down
#: Ties in :func:`put_down_cell`: distances that agree to this many decimals (cells) are equal.
TIE_DECIMALS = 9


def put_down_cell(
    point: tuple[float, float],
    items: np.ndarray,
    sinks: Iterable[Sink] = (),
    *,
    reach: int = 3,
    occupied: np.ndarray | Callable[[int, int], bool] | None = None,
) -> tuple[int, int] | None:
    """The lattice cell where an item lost at ``point`` goes back, or None if none is free.

    The candidates are the cells (x, y) of the square of ``2 reach + 1`` cells a side
    centred on the cell holding ``point`` (``|x - floor(px)| <= reach``, likewise y) that
    are inside the lattice, hold no item, are not a cell of any of ``sinks`` and are not
    ``occupied``. The one chosen is the nearest: the smallest distance from ``point`` to the
    cell's centre, ties (distances equal to :data:`TIE_DECIMALS` decimals) to the smaller x,
    then to the smaller y. The rule is the same on every backend.

    Args:
        point: where the item was (cells): the grid puts it down from the robot's cell
            centre, the continuous backend from where the gripper held it.
        items: the ``(size, size)`` item lattice; nonzero cells are taken.
        sinks: rectangles of cells never chosen (the sinks).
        reach: half the side of the square searched (cells).
        occupied: where bodies stand: a ``(size, size)`` array, nonzero where a body is,
            or a predicate ``(x, y) -> bool`` asked only of the free candidates, nearest
            first, until one says no (for a costly overlap test); None: no bodies.

    Returns:
        The cell ``(x, y)``, or None when no candidate is free.
    """
    size_x, size_y = items.shape
    px, py = math.floor(point[0]), math.floor(point[1])
    span = np.arange(-reach, reach + 1)
    cx = np.repeat(px + span, span.size)
    cy = np.tile(py + span, span.size)
    ok = (cx >= 0) & (cx < size_x) & (cy >= 0) & (cy < size_y)
    cx, cy = cx[ok], cy[ok]
    free = items[cx, cy] == 0
    for s in sinks:
        free &= ~((cx >= s.x0) & (cx < s.x1) & (cy >= s.y0) & (cy < s.y1))
    if occupied is not None and not callable(occupied):
        free &= np.asarray(occupied)[cx, cy] == 0
    cx, cy = cx[free], cy[free]
    if not cx.size:
        return None
    dist = np.round(np.hypot(cx + 0.5 - point[0], cy + 0.5 - point[1]), TIE_DECIMALS)
    order = np.lexsort((cy, cx, dist))
    for x, y in zip(cx[order].tolist(), cy[order].tolist(), strict=True):
        if not callable(occupied) or not occupied(x, y):
            return x, y
    return None


def bodies_block(
    centres: np.ndarray, clearance: np.ndarray, half: float
) -> Callable[[int, int], bool]:
    """A :func:`put_down_cell` predicate: whether an item square at (x, y) would hit a body.

    Args:
        centres: ``(m, 2)`` centres of the bodies (cells): robots, carried items.
        clearance: ``(m,)`` how far each body reaches from its centre (cells), plus any
            margin; a body blocks a cell when the item square's nearest point is nearer.
        half: the item square's half side (cells).
    """
    bx = np.asarray(centres, dtype=float)[:, 0]
    by = np.asarray(centres, dtype=float)[:, 1]
    reach = np.asarray(clearance, dtype=float)

    def blocked(x: int, y: int) -> bool:
        gx = np.maximum(np.abs(bx - (x + 0.5)) - half, 0.0)
        gy = np.maximum(np.abs(by - (y + 0.5)) - half, 0.0)
        return bool((np.hypot(gx, gy) < reach).any())

    return blocked


# --------------------------------------------------------------------------- destroyed robots
def mask_perceptions(
    perceptions: list[Perception | None], destroyed: np.ndarray
) -> list[Perception | None]:
    """``sense``'s list with None for every destroyed robot (indices stay robot ids).

    ``Trial.step`` turns a None into ``STOP`` without asking the controller; the backend
    masks anyway, so that a direct backend user never reads a wreck's senses.
    """
    if not destroyed.any():
        return perceptions
    return [None if d else p for p, d in zip(perceptions, destroyed.tolist(), strict=True)]


def mask_actions(actions: Sequence[Action], destroyed: np.ndarray) -> Sequence[Action]:
    """``step``'s actions with every destroyed robot's replaced by ``STOP``.

    A wreck neither moves, grips, releases nor broadcasts, whatever it was given.
    """
    if not destroyed.any():
        return actions
    return [STOP if d else a for a, d in zip(actions, destroyed.tolist(), strict=True)]
