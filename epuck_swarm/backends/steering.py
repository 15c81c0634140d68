"""Where each continuous e-puck drives this step: the flocking attractors, and how to get there.

Once per step (``physics.replan_every`` ticks) every moving robot gets a direction of travel,
the room it has along it (for the brake) and whether it drives there forwards or backs
towards it. Pure numpy over all robots at once, on the sensing :class:`~.sensing.Scene`;
:mod:`.continuous` turns the result into wheel speeds every tick.

The choices that the source leaves open for a body in continuous space, each a named
parameter (``navigation`` and ``physics`` sections):

- **Which robots are obstacles** (``navigation.avoid_robots``). The source's grid robot
  treats every occupied cell alike. A driving e-puck is not a fixed obstacle: it is gone a
  moment later, and a crowd of robots each steering around all the others zig-zags and
  jams (scenario B: 240 NP items delivered in 600 steps against 390 when robots avoid only
  robots standing still; docs/continuous.md). By default robots avoid items, walls and
  robots that are not driving (waiting, dancing, offloading, destroyed); driving robots
  meet as bodies and slide past each other.
- **Blocked** (every direction of the fan has less than ``1 - stop_clarity`` of the depth
  free): the robot turns to the clearest direction of the whole circle, unless it is
  driving straight at an item to grip it.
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

from ..config import Navigation, Physics
from ..navigation import candidate_offsets, local_attractor
from . import sensing
from .drive import wrap

#: ``navigation.avoid_robots`` values.
AVOID_ROBOTS = ("stopped", "all")
#: ``physics.reverse`` values.
REVERSE_MODES = ("confined", "never")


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


class Steering:
    """The per-step choice of direction for a swarm of continuous e-pucks."""

    def __init__(self, nav: Navigation, phys: Physics, body: Body):
        self.nav = nav
        self.phys = phys
        self.body = body
        self.offsets = candidate_offsets(nav.field_of_view, nav.candidates)
        self.centre = int(np.argmin(np.abs(self.offsets)))
        n_around = nav.candidates * 2
        self.around = np.arange(n_around) * (2 * math.pi / n_around)

    def plan(
        self,
        scene: sensing.Scene,
        goal: np.ndarray,
        moving: np.ndarray,
        avoid: np.ndarray,
        target: np.ndarray,
        carried: np.ndarray,
    ) -> Plan:
        """Choose every robot's direction, room and drive sense.

        Args:
            scene: where everything is now.
            goal: ``(n,)`` world direction of each global attractor (rad).
            moving: ``(n,)`` which robots asked to move.
            avoid: ``(n,)`` which steer around obstacles (``Action.avoid``).
            target: ``(n,)`` distance to what a robot drives at (inf: not known).
            carried: ``(n,)`` Kind value of each robot's carried item (0 for none).
        """
        nav = self.nav
        n = goal.shape[0]
        rows = np.arange(n)
        angles = goal[:, None] + self.offsets[None, :]
        include = None if nav.avoid_robots == "all" else ~moving[scene.owner]
        static, others = sensing.clearance(scene, angles, nav.depth, bodies=False, include=include)
        loaded = np.flatnonzero(carried)
        confined = np.zeros(0, dtype=np.int64)
        if self.phys.reverse == "confined" and loaded.size:
            confined = loaded[~sensing.rotation_clear(scene, loaded, self.body.carry_sweep)]
        if loaded.size:  # a loaded robot pushes its item ahead: the item needs room too
            item = sensing.front_clearance(
                scene, loaded, angles[loaded], nav.depth, self.body.carry_front, self.body.half
            )
            if confined.size:
                # A robot that cannot turn where it stands travels the directions behind
                # it backwards, its body leading: there the item needs no room of its own.
                back = np.abs(wrap(angles[loaded] - scene.theta[loaded][:, None])) > math.pi / 2
                back &= np.isin(loaded, confined)[:, None]
                item = np.where(back, nav.depth, item)
            static = static.copy()
            static[loaded] = np.minimum(static[loaded], item)
        clear = np.minimum(static, others)
        kappa = 1.0 - clear / nav.depth
        choice = local_attractor(kappa, self.offsets, nav.field_of_view, nav.avoid_weight)
        choice = np.where(avoid, choice, self.centre)
        self._approach(choice, clear, moving & ~avoid & np.isfinite(target), target)
        direction = angles[rows, choice]
        free = clear[rows, choice]
        blocked = moving & avoid & (kappa[rows, choice] >= nav.stop_clarity)
        if blocked.any():
            self._escape(scene, np.flatnonzero(blocked), include, goal, direction, free)
        reverse = np.zeros(n, dtype=bool)
        if confined.size:
            reverse[confined] = (
                np.abs(wrap(direction[confined] - scene.theta[confined])) > math.pi / 2
            )
        return Plan(direction, free, reverse)

    def way_out(self, scene: sensing.Scene, rows: np.ndarray) -> np.ndarray:
        """The direction with the most room over the whole circle, every robot an obstacle.

        For robots that drove and stayed put for ``navigation.backoff_after`` steps: the
        crowd they push against is no longer taken to move out of their way.
        """
        sub, _ = subset(scene, rows)
        around = scene.theta[rows][:, None] + self.around[None, :]
        room = sensing.clearance(sub, around, self.nav.depth)
        return around[np.arange(rows.size), np.argmax(room, axis=1)]

    def _approach(
        self, choice: np.ndarray, clear: np.ndarray, mask: np.ndarray, target: np.ndarray
    ) -> None:
        """Steer robots driving at a seen object around what lies nearer than it."""
        rows = np.flatnonzero(mask)
        if not rows.size:
            return
        b = self.body
        horizon = target[rows] - b.radius - b.half * math.sqrt(2.0) - self.nav.approach_margin
        c = clear[rows]
        kappa = np.where(c < horizon[:, None], 1.0 - c / self.nav.depth, 0.0)
        around = local_attractor(kappa, self.offsets, self.nav.field_of_view, self.nav.avoid_weight)
        choice[rows] = np.where(horizon > 0, around, self.centre)

    def _escape(
        self,
        scene: sensing.Scene,
        rows: np.ndarray,
        include: np.ndarray | None,
        goal: np.ndarray,
        direction: np.ndarray,
        free: np.ndarray,
    ) -> None:
        """Send blocked robots the best way out over the whole circle.

        The flocking attractors again, over all directions (directness measured against the
        goal over half a turn), among the directions that are not blocked themselves; the
        clearest direction when all are. Waiting instead would never clear a crowd that
        blocks itself, and the plain clearest direction leads back into the dead end of a
        tunnel rather than on round its bend.
        """
        nav = self.nav
        sub, keep = subset(scene, rows, include)
        around = scene.theta[rows][:, None] + self.around[None, :]
        c = sensing.clearance(sub, around, nav.depth, include=keep)
        kappa = 1.0 - c / nav.depth
        if nav.escape == "attractor":
            off = np.abs(wrap(around - goal[rows][:, None])) / math.pi
            d = nav.avoid_weight * kappa + (1.0 - nav.avoid_weight) * off
            d = np.where(kappa < nav.stop_clarity, d, np.inf)
            best = np.where(np.isfinite(d).any(axis=1), np.argmin(d, axis=1), np.argmax(c, axis=1))
        else:
            best = np.argmax(c, axis=1)
        k = np.arange(rows.size)
        direction[rows] = around[k, best]
        free[rows] = c[k, best]


def subset(
    scene: sensing.Scene, rows: np.ndarray, include: np.ndarray | None = None
) -> tuple[sensing.Scene, np.ndarray | None]:
    """The same scene with rays cast from some robots only (all bodies still obstacles).

    The chosen robots' circles move to the front so that row i of the subset is robot
    ``rows[i]``; owners are renumbered to match, and ``include`` (one flag per circle) is
    reordered with them.
    """
    n = scene.x.shape[0]
    order = np.concatenate([rows, np.setdiff1d(np.arange(len(scene.circles)), rows)])
    remap = np.full(n, -1, dtype=np.int64)
    remap[rows] = np.arange(rows.size)
    owner = scene.owner[order]
    # Bodies of robots outside the subset keep a distinct owner id that is never a ray row.
    new_owner = np.where(remap[owner] >= 0, remap[owner], rows.size + owner)
    sub = sensing.Scene(
        scene.lattice,
        scene.half,
        scene.x[rows],
        scene.y[rows],
        scene.theta[rows],
        scene.radius,
        scene.circles[order],
        new_owner,
    )
    return sub, None if include is None else include[order]
