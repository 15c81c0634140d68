"""Where a run's time goes: stuck robots, grips, pick-ups and round trips, on any backend.

The measures need nothing but what every backend shows observers (true poses, carried items)
and the actions the controllers asked for, so they mean the same on both backends:

- a robot-step is **stuck** when the robot asked to move (a heading and a speed > 0, or a
  wheel speed that is not 0) and its centre moved less than :data:`STUCK_DISTANCE` over the
  step. On the grid that is exactly a refused move (a move is a whole cell or nothing); in
  continuous space it is a robot pushing against something, turning on the spot for a whole
  step, or wedged;
- a **failed grip** is a grip request that took nothing (the item was out of reach or another
  robot took it first);
- a **round trip** is the time from a robot's delivery (or the start) to its next delivery,
  split into the way out (to the pick-up) and the way home.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from .contract import Kind
from .swarm import commands_of

if TYPE_CHECKING:
    from .swarm import SwarmColumns
    from .trial import Trial

#: ``Kind.NOTHING`` as a plain int: numpy compares an array with an Enum member 7 times
#: slower than with an int (3.7 against 0.5 us for 50 robots).
EMPTY = int(Kind.NOTHING)

#: A robot that asked to move and whose centre moved less than this over a step (cells) is
#: stuck: a tenth of a cell is a seventh of what a cruising e-puck covers in a step.
STUCK_DISTANCE = 0.1


def _count_by(counter: Counter[str], codes: np.ndarray, names: Sequence[str]) -> None:
    """Add to ``counter`` how many of ``codes`` each name has (names by code)."""
    if not codes.size:
        return
    for code, k in enumerate(np.bincount(codes, minlength=len(names)).tolist()):
        if k:
            counter[names[code]] += k


def _mean(values: Sequence[float]) -> float:
    return float(np.mean(values)) if values else float("nan")


def _share(part: int, whole: int) -> float:
    return part / whole if whole else float("nan")


class MotionMeter:
    """Counts stuck robot-steps (by state and by cell), grips and round trips of one trial.

    Call :meth:`start` before the first step and :meth:`after_step` after every step; read
    :meth:`period_stuck_share` at each time-series sample and :meth:`summary` at the end.
    """

    def __init__(self) -> None:
        self._xy: np.ndarray | None = None
        self._carried: np.ndarray | None = None
        self._size = 0
        self.asked = 0  # robot-steps that asked to move
        self.stuck = 0  # of those, the stuck ones
        self._period = [0, 0]  # asked, stuck since the last sample
        self.asked_by_state: Counter[str] = Counter()
        self.stuck_by_state: Counter[str] = Counter()
        self.stuck_cells: Counter[int] = Counter()  # flat cell x * size + y -> stuck steps
        self.grips = 0
        self.failed_grips = 0
        self.pickups = 0
        self.robot_steps = 0
        self._trip_start: np.ndarray | None = None  # step of the last delivery (or 0)
        self._picked_at: np.ndarray | None = None  # step of the pick-up of the carried item
        self.trips_out: list[int] = []
        self.trips_home: list[int] = []

    def start(self, trial: Trial) -> None:
        """Remember where every robot is and what it carries at t = 0."""
        b = trial.backend
        self._xy = np.asarray(b.poses())[:, :2].copy()
        self._carried = np.asarray(b.carried()).copy()
        self._size = int(trial.world.size)
        n = self._xy.shape[0]
        self._trip_start = np.zeros(n, dtype=np.int64)
        self._picked_at = np.full(n, -1, dtype=np.int64)

    def after_step(self, trial: Trial, cols: SwarmColumns) -> None:
        """Count the step just done; ``cols`` are the swarm's state columns after it."""
        assert self._xy is not None and self._carried is not None, "start() comes first"
        b = trial.backend
        xy = np.asarray(b.poses())[:, :2]
        carried = np.asarray(b.carried())
        n = xy.shape[0]
        self.robot_steps += n
        cmd = commands_of(trial)
        if len(cmd) == n:
            asked = cmd.asked_to_move()
            d = xy - self._xy
            stuck = asked & (d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] < STUCK_DISTANCE**2)
            n_asked, n_stuck = int(np.count_nonzero(asked)), int(np.count_nonzero(stuck))
            self.asked += n_asked
            self.stuck += n_stuck
            self._period[0] += n_asked
            self._period[1] += n_stuck
            _count_by(self.asked_by_state, cols.state[asked], cols.state_names)
            if n_stuck:
                _count_by(self.stuck_by_state, cols.state[stuck], cols.state_names)
                cells = np.floor(xy[stuck]).astype(np.int64)
                self.stuck_cells.update((cells[:, 0] * self._size + cells[:, 1]).tolist())
            gripping = np.flatnonzero((cmd.grip != EMPTY) & (self._carried == EMPTY))
            if gripping.size:
                self.grips += int(gripping.size)
                self.failed_grips += int(np.count_nonzero(carried[gripping] == EMPTY))
        disabled = getattr(b, "disabled", None)
        self._trips(trial.t, carried, np.zeros(n, bool) if disabled is None else disabled)
        self._xy = xy.copy()
        self._carried = carried.copy()

    def _trips(self, t: int, carried: np.ndarray, disabled: np.ndarray) -> None:
        assert self._picked_at is not None and self._trip_start is not None  # set by start()
        before = self._carried
        assert before is not None  # set by start()
        if np.array_equal(before, carried):  # most steps nobody picks or drops
            return
        picked = np.flatnonzero((before == EMPTY) & (carried != EMPTY))
        if picked.size:
            self.pickups += int(picked.size)
            self._picked_at[picked] = t
        dropped = np.flatnonzero((before != EMPTY) & (carried == EMPTY) & ~disabled)
        for i in dropped.tolist():  # a drop by a working robot is a delivery
            if self._picked_at[i] >= 0:
                self.trips_out.append(int(self._picked_at[i] - self._trip_start[i]))
                self.trips_home.append(int(t - self._picked_at[i]))
            self._trip_start[i] = t
            self._picked_at[i] = -1

    def period_stuck_share(self) -> float:
        """The stuck share since the last call (NaN if no robot asked to move), then reset."""
        asked, stuck = self._period
        self._period = [0, 0]
        return _share(stuck, asked)

    def summary(self) -> dict[str, Any]:
        """The run's totals, as plain values for JSON and result rows."""
        out_, home = self.trips_out, self.trips_home
        cells = sorted(self.stuck_cells.items())
        return {
            "stuck_share": _share(self.stuck, self.asked),
            "stuck_share_by_state": {
                s: _share(self.stuck_by_state[s], a) for s, a in sorted(self.asked_by_state.items())
            },
            "moving_share_by_state": {
                s: _share(a, self.asked) for s, a in sorted(self.asked_by_state.items())
            },
            "pickups": self.pickups,
            "pickups_per_robot_step": _share(self.pickups, self.robot_steps),
            "grips": self.grips,
            "failed_grips": self.failed_grips,
            "round_trips": len(home),
            "round_trip_steps": _mean([a + b for a, b in zip(out_, home, strict=True)]),
            "trip_out_steps": _mean(out_),
            "trip_home_steps": _mean(home),
            "stuck_cells": [c for c, _ in cells],
            "stuck_counts": [k for _, k in cells],
        }
