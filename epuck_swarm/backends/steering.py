"""Where each continuous e-puck drives this step: the flocking attractors, and how to get there.

Once per step (``physics.replan_every`` ticks) every moving robot gets a direction of travel,
the room it has along it (for the brake) and whether it drives there forwards or backs
towards it: one compiled pass over the robots (numba) on the sensing :class:`~.sensing.Scene`;
:mod:`.continuous` turns the result into wheel speeds every tick.

The choices that the source leaves open for a body in continuous space, each a named
parameter (``navigation`` and ``physics`` sections):

- **Which robots are obstacles** (``navigation.avoid_robots``). The source's grid robot
  treats every occupied cell alike. A driving e-puck is not a fixed obstacle: it is gone a
  moment later, and a crowd of robots each steering around all the others zig-zags and
  jams (docs/continuous.md). By default robots avoid items, walls and robots that are not
  driving (waiting, dancing, offloading, destroyed); driving robots meet as bodies and
  slide past each other.
- **Blocked** (every direction of the fan has less than ``1 - stop_clarity`` of the depth
  free): the robot turns to the best way out over the whole circle, unless it is driving
  straight at an item to grip it.
- **Approaching a seen item** (``Action.avoid`` off with a target distance): the robot
  steers around obstacles nearer than the item's closest corner and ignores the rest,
  which may be the item itself.
- **Carrying** (``physics.reverse``): a loaded robot pushes its item ahead, so the item's
  room counts too. One whose way lies behind it and that cannot turn on the spot (its item
  would hit an item or a wall) backs towards it, its back leading, until it can turn.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..config import Navigation, Physics
from ..navigation import candidate_offsets
from . import sensing
from .kernels import INF
from .sensing import (
    Rays,
    circles_along,
    item_lead,
    item_static,
    rotate,
    static_clearance,
    turn_clear,
    wrap,
)

#: ``navigation.avoid_robots`` values.
AVOID_ROBOTS = ("stopped", "all")
#: ``physics.reverse`` values.
REVERSE_MODES = ("confined", "never")
#: ``navigation.escape`` values.
ESCAPES = ("attractor", "clearest")


@dataclass
class Plan:
    """This step's choice for every robot.

    Attributes:
        direction: ``(n,)`` world direction of travel (rad).
        free: ``(n,)`` room along it before a contact (cells), for the brake.
        reverse: ``(n,)`` which robots back along ``direction`` instead of facing it.
    """

    direction: np.ndarray
    free: np.ndarray
    reverse: np.ndarray


@dataclass
class Body:
    """The geometry of a robot and its load, in cells.

    Attributes:
        radius: the body's radius.
        half: half the side of an item.
        carry_front: from the robot's centre to the carried item's front face.
        carry_sweep: the farthest point of a loaded robot from its centre, plus the turning
            margin: what must be clear for it to turn on the spot.
    """

    radius: float
    half: float
    carry_front: float
    carry_sweep: float


@njit(cache=True, nogil=True)
def _attractor(kappa, order, directness, weight):  # pragma: no cover
    """The local attractor: the candidate of smallest d_q = lambda kappa + (1 - lambda) iota.

    Both terms are penalties (SPEC 10); ties go to the first candidate in ``order``
    (nearest the goal direction first), which keeps the choice deterministic.
    """
    best = order[0]
    best_d = INF
    for t in range(order.shape[0]):
        q = order[t]
        d = weight * kappa[q] + (1.0 - weight) * directness[q]
        if d < best_d:
            best_d = d
            best = q
    return best


@njit(cache=True, nogil=True)
def _plan(
    flat,
    size,
    half,
    x,
    y,
    th,
    r,
    cx,
    cy,
    cr,
    owner,
    nj,
    nd2,
    nc,
    goal,
    moving,
    avoid,
    target,
    carried,
    backing,
    off_c,
    off_s,
    off_step,
    offsets,
    order,
    directness,
    around_c,
    around_s,
    around_step,
    centre,
    depth,
    weight,
    stop_clarity,
    approach_margin,
    escape_attractor,
    avoid_all,
    reverse_confined,
    carry_front,
    carry_sweep,
    direction,
    free,
    reverse,
):  # pragma: no cover
    n = x.shape[0]
    k = offsets.shape[0]
    m = around_c.shape[0]
    reach_disc2 = (depth + 3.0 * r) ** 2
    reach_item2 = (depth + 2.0 * r + carry_front) ** 2
    lead = item_lead(carry_front, half)
    include = np.ones(cx.shape[0], dtype=np.bool_)
    if not avoid_all:  # robots that drive are not obstacles to steer around
        for c in range(cx.shape[0]):
            include[c] = not moving[owner[c]]
    none = np.ones(0, dtype=np.bool_)
    ux, uy, tb = np.empty(k), np.empty(k), np.empty(k)
    ti_, cb = np.empty(k), np.empty(k, dtype=np.int64)
    static, clear, kappa = np.empty(k), np.empty(k), np.empty(k)
    eux, euy, et, room = np.empty(m), np.empty(m), np.empty(m), np.empty(m)
    ec = np.empty(m, dtype=np.int64)
    for i in range(n):
        reverse[i] = False
        if not moving[i]:
            direction[i] = goal[i]
            free[i] = 0.0
            continue
        xi, yi, ti = x[i], y[i], th[i]
        row_j, row_d, row_c = nj[i], nd2[i], nc[i]
        rotate(goal[i], off_c, off_s, ux, uy)
        circles_along(
            xi,
            yi,
            goal[i] + offsets[0],
            off_step,
            False,
            ux,
            uy,
            cx,
            cy,
            cr,
            row_j,
            row_d,
            row_c,
            reach_disc2,
            r,
            include,
            not avoid_all,
            tb,
            cb,
        )
        for q in range(k):
            bod = min(max(tb[q], 0.0), depth)
            static[q] = static_clearance(flat, size, half, xi, yi, r, ux[q], uy[q], depth, bod)
        confined = False
        if carried[i] != 0:  # a loaded robot pushes its item ahead: the item needs room too
            confined = reverse_confined and not turn_clear(flat, size, half, xi, yi, carry_sweep)
            circles_along(
                xi,
                yi,
                goal[i] + offsets[0],
                off_step,
                False,
                ux,
                uy,
                cx,
                cy,
                cr,
                row_j,
                row_d,
                row_c,
                reach_item2,
                half,
                none,
                False,
                ti_,
                cb,
            )
            for q in range(k):
                if confined and abs(wrap(goal[i] + offsets[q] - ti)) > math.pi / 2:
                    # It cannot turn where it stands, so it travels the directions behind
                    # it backwards, its body leading: there the item needs no room.
                    continue
                cap = min(static[q], min(max(tb[q], 0.0), depth))
                item = item_static(
                    flat, size, half, xi, yi, ux[q], uy[q], depth, carry_front, half, cap
                )
                item = min(max(min(item, ti_[q] - lead), 0.0), depth)
                static[q] = min(static[q], item)
        for q in range(k):
            clear[q] = min(static[q], min(max(tb[q], 0.0), depth))
            kappa[q] = 1.0 - clear[q] / depth
        if confined and backing[i]:
            # Backing out of a pocket, it keeps backing while there is room behind it,
            # until it can turn: one that drove back in would meet the same choice again.
            room_behind = False
            for q in range(k):
                if abs(wrap(goal[i] + offsets[q] - ti)) > math.pi / 2:
                    room_behind = room_behind or kappa[q] < stop_clarity
            if room_behind:
                for q in range(k):
                    if abs(wrap(goal[i] + offsets[q] - ti)) <= math.pi / 2:
                        kappa[q] = INF
        choice = _attractor(kappa, order, directness, weight) if avoid[i] else centre
        if not avoid[i] and target[i] < INF:
            # Driving at a seen object: steer around what lies nearer than its corner.
            horizon = target[i] - r - half * math.sqrt(2.0) - approach_margin
            if horizon > 0:
                for q in range(k):
                    kappa[q] = 1.0 - clear[q] / depth if clear[q] < horizon else 0.0
                choice = _attractor(kappa, order, directness, weight)
            else:
                choice = centre
            blocked = False
        else:
            blocked = avoid[i] and kappa[choice] >= stop_clarity
        direction[i] = goal[i] + offsets[choice]
        free[i] = clear[choice]
        if blocked:
            # The flocking attractors again, over the whole circle (directness against the
            # goal over half a turn), among directions not blocked themselves; the clearest
            # when all are. Waiting would never clear a crowd that blocks itself, and the
            # plain clearest direction leads back into a tunnel's dead end.
            rotate(ti, around_c, around_s, eux, euy)
            circles_along(
                xi,
                yi,
                ti,
                around_step,
                True,
                eux,
                euy,
                cx,
                cy,
                cr,
                row_j,
                row_d,
                row_c,
                reach_disc2,
                r,
                include,
                not avoid_all,
                et,
                ec,
            )
            keep_back = False
            for q in range(m):
                bod = min(max(et[q], 0.0), depth)
                s = static_clearance(flat, size, half, xi, yi, r, eux[q], euy[q], depth, bod)
                room[q] = min(s, bod)
                if confined and backing[i] and abs(wrap(q * around_step)) > math.pi / 2:
                    keep_back = keep_back or 1.0 - room[q] / depth < stop_clarity
            best_d = INF
            best = -1
            widest = -1
            for q in range(m):
                if keep_back and abs(wrap(q * around_step)) <= math.pi / 2:
                    continue  # still backing out: only the ways behind it
                if widest < 0 or room[q] > room[widest]:
                    widest = q
                kap = 1.0 - room[q] / depth
                if escape_attractor and kap < stop_clarity:
                    off = abs(wrap(ti + q * around_step - goal[i])) / math.pi
                    d = weight * kap + (1.0 - weight) * off
                    if d < best_d:
                        best_d = d
                        best = q
            if best < 0:
                best = widest
            direction[i] = ti + best * around_step
            free[i] = room[best]
        if confined:
            reverse[i] = abs(wrap(direction[i] - ti)) > math.pi / 2


@njit(cache=True, nogil=True)
def _way_out(
    flat,
    size,
    half,
    x,
    y,
    th,
    r,
    cx,
    cy,
    cr,
    nj,
    nd2,
    nc,
    rows,
    around_c,
    around_s,
    around_step,
    depth,
    out,
):  # pragma: no cover
    reach2 = (depth + 3.0 * r) ** 2
    m = around_c.shape[0]
    none = np.ones(0, dtype=np.bool_)
    ux, uy, t = np.empty(m), np.empty(m), np.empty(m)
    c = np.empty(m, dtype=np.int64)
    for a in range(rows.shape[0]):
        i = rows[a]
        rotate(th[i], around_c, around_s, ux, uy)
        circles_along(
            x[i],
            y[i],
            th[i],
            around_step,
            True,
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
            none,
            False,
            t,
            c,
        )
        best = 0
        best_room = -1.0
        for q in range(m):
            bod = min(max(t[q], 0.0), depth)
            s = static_clearance(flat, size, half, x[i], y[i], r, ux[q], uy[q], depth, bod)
            room = min(s, bod)
            if room > best_room:
                best_room = room
                best = q
        out[a] = th[i] + best * around_step


class Steering:
    """The per-step choice of direction for a swarm of continuous e-pucks."""

    def __init__(self, nav: Navigation, phys: Physics, body: Body):
        self.nav = nav
        self.phys = phys
        self.body = body
        self.offsets = candidate_offsets(nav.field_of_view, nav.candidates)
        self.centre = int(np.argmin(np.abs(self.offsets)))
        self.order = np.argsort(np.abs(self.offsets), kind="stable").astype(np.int64)
        self.directness = np.minimum(
            np.abs(self.offsets) / max(nav.field_of_view / 2.0, 1e-12), 1.0
        )
        self.fan = Rays.at(self.offsets)
        n_around = nav.candidates * 2
        self.around = Rays.at(np.arange(n_around) * (2 * math.pi / n_around))

    def reach(self) -> float:
        """How far (centre to centre) the plan looks for bodies."""
        b = self.body
        return max(self.nav.depth + 3 * b.radius, self.nav.depth + 2 * b.radius + b.carry_front)

    def plan(
        self,
        scene: sensing.Scene,
        goal: np.ndarray,
        moving: np.ndarray,
        avoid: np.ndarray,
        target: np.ndarray,
        carried: np.ndarray,
        backing: np.ndarray | None = None,
    ) -> Plan:
        """Choose every moving robot's direction, room and drive sense.

        Args:
            scene: where everything is now.
            goal: ``(n,)`` world direction of each global attractor (rad).
            moving: ``(n,)`` which robots asked to move (the others keep ``goal``).
            avoid: ``(n,)`` which steer around obstacles (``Action.avoid``).
            target: ``(n,)`` distance to what a robot drives at (inf: not known).
            carried: ``(n,)`` Kind value of each robot's carried item (0 for none).
            backing: ``(n,)`` which robots backed along their last plan (``Plan.reverse``);
                None: none.
        """
        nav, b = self.nav, self.body
        n = goal.shape[0]
        j, d2, count = scene.index(self.reach())
        plan = Plan(np.zeros(n), np.zeros(n), np.zeros(n, dtype=np.bool_))
        _plan(
            scene.flat,
            scene.size,
            scene.half,
            scene.x,
            scene.y,
            scene.theta,
            b.radius,
            scene.cx,
            scene.cy,
            scene.cr,
            scene.owner,
            j,
            d2,
            count,
            np.ascontiguousarray(goal, dtype=np.float64),
            np.ascontiguousarray(moving),
            np.ascontiguousarray(avoid),
            np.ascontiguousarray(target, dtype=np.float64),
            np.ascontiguousarray(carried, dtype=np.int64),
            np.zeros(n, dtype=np.bool_) if backing is None else np.ascontiguousarray(backing),
            self.fan.cos,
            self.fan.sin,
            self.fan.step,
            self.offsets,
            self.order,
            self.directness,
            self.around.cos,
            self.around.sin,
            self.around.step,
            self.centre,
            float(nav.depth),
            float(nav.avoid_weight),
            float(nav.stop_clarity),
            float(nav.approach_margin),
            nav.escape == "attractor",
            nav.avoid_robots == "all",
            self.phys.reverse == "confined",
            float(b.carry_front),
            float(b.carry_sweep),
            plan.direction,
            plan.free,
            plan.reverse,
        )
        return plan

    def way_out(self, scene: sensing.Scene, rows: np.ndarray) -> np.ndarray:
        """The direction with the most room over the whole circle, every robot an obstacle.

        For robots that drove and stayed put for ``navigation.backoff_after`` steps: the
        crowd they push against is no longer taken to move out of their way.
        """
        j, d2, count = scene.index(self.nav.depth + 3 * self.body.radius)
        out = np.zeros(rows.size)
        _way_out(
            scene.flat,
            scene.size,
            scene.half,
            scene.x,
            scene.y,
            scene.theta,
            self.body.radius,
            scene.cx,
            scene.cy,
            scene.cr,
            j,
            d2,
            count,
            np.ascontiguousarray(rows, dtype=np.int64),
            self.around.cos,
            self.around.sin,
            self.around.step,
            float(self.nav.depth),
            out,
        )
        return out
