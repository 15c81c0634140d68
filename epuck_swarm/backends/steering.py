"""Where each continuous e-puck drives this step: the flocking attractors, and how to get there.

Once per step (``physics.replan_every`` ticks) every moving robot gets a direction of travel,
the room it has along it (for the brake) and whether it drives there forwards or backs
towards it: one compiled pass over the robots (numba) on the sensing :class:`~.Scene`;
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

from ..config import Navigation, Physics
from ..navigation import candidate_offsets
from . import attractors
from .rays import (
    Rays,
)
from .scene import Scene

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
        scene: Scene,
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
        attractors.plan(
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

    def way_out(self, scene: Scene, rows: np.ndarray) -> np.ndarray:
        """The direction with the most room over the whole circle, every robot an obstacle.

        For robots that drove and stayed put for ``navigation.backoff_after`` steps: the
        crowd they push against is no longer taken to move out of their way.
        """
        j, d2, count = scene.index(self.nav.depth + 3 * self.body.radius)
        out = np.zeros(rows.size)
        attractors.way_out(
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
