"""Where a run's time goes: stuck robots, grips, pick-ups and round trips, on any backend.

The measures need nothing but what every backend shows observers (true poses, carried items)
and the actions the controllers asked for, so they mean the same on both backends:

- a robot-step is **stuck** when the robot asked to move (a heading and a speed > 0, or a
  wheel speed that is not 0) and its centre moved less than :data:`STUCK_DISTANCE` over the
  step. On the grid that is exactly a refused move (a move is a whole cell or nothing); in
  continuous space it is a robot pushing against something, turning on the spot for a whole
  step, or wedged;
- a **grip** is one attempt to pick an item up: a run of consecutive steps on which an
  empty-handed robot asks to grip, begun on the step the request rises. It ends on the step it
  takes an item, or as a **failed grip** on the first step it no longer asks while still
  empty-handed (the item was out of reach, or another robot took it first), or at the trial's
  end. A controller that asks once, when an item is in reach, makes one-step attempts; one that
  holds its grip flag on while it searches (the evolved forager) makes one attempt per trip, not
  one per step;
- a **round trip** is the time from a robot's delivery (or the start) to its next delivery,
  split into the way out (to the pick-up) and the way home.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numba import njit

from . import state
from .contract import Kind
from .state import N_ROBOTS, Field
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


def _add_counts(counter: Counter[str], by_code: np.ndarray, names: Sequence[str]) -> None:
    """Add to ``counter`` the robots counted per code (``by_code[code]``; names by code)."""
    for code, k in enumerate(by_code.tolist()):
        if k:
            counter[names[code]] += k


@njit(cache=True, nogil=True)
def _count_step(
    pose,
    before,
    heading,
    speed,
    wheeled,
    wheels,
    grip,
    state,
    n_states,
    was_carried,
    carried,
    gripping,
    stuck2,
    size,
):  # pragma: no cover
    """One pass over the robots: who asked to move and who of them was stuck, by state.

    Returns:
        ``(asked_by, stuck_by, cells, asked, grips, failed, gripping)``: robots that asked to
        move and stuck ones per state code, the stuck robots' flat cells in robot order, how
        many asked, grip attempts begun and failed this step, and the robots whose attempt
        goes on (``gripping`` is the last step's; see the module docstring).
    """
    n = pose.shape[0]
    asked_by = np.zeros(n_states, dtype=np.int64)
    stuck_by = np.zeros(n_states, dtype=np.int64)
    cells = np.empty(n, dtype=np.int64)
    still = np.empty(n, dtype=np.bool_)
    n_stuck = 0
    n_asked = 0
    grips = 0
    failed = 0
    for i in range(n):
        asked = (not math.isnan(heading[i]) and speed[i] > 0) or (
            wheeled[i] and (wheels[i, 0] != 0.0 or wheels[i, 1] != 0.0)
        )
        if asked:
            asked_by[state[i]] += 1
            n_asked += 1
            dx = pose[i, 0] - before[i, 0]
            dy = pose[i, 1] - before[i, 1]
            if dx * dx + dy * dy < stuck2:
                stuck_by[state[i]] += 1
                cells[n_stuck] = int(math.floor(pose[i, 0])) * size + int(math.floor(pose[i, 1]))
                n_stuck += 1
        asks = grip[i] != EMPTY and was_carried[i] == EMPTY  # a request while carrying is none
        if asks and not gripping[i]:
            grips += 1
        if gripping[i] and not asks:
            failed += 1
        still[i] = asks and carried[i] == EMPTY  # still empty-handed: the attempt goes on
    return asked_by, stuck_by, cells[:n_stuck], n_asked, grips, failed, still


@njit(cache=True, nogil=True)
def same(before, now):  # pragma: no cover
    """Whether two equal-length arrays hold the same values, as ``np.array_equal``.

    One compiled call: the observers ask it of the carried items every step.
    """
    for i in range(before.shape[0]):
        if before[i] != now[i]:
            return False
    return True


def _mean(values: Sequence[float]) -> float:
    return float(np.mean(values)) if values else float("nan")


def _share(part: int, whole: int) -> float:
    return part / whole if whole else float("nan")


class MotionMeter:
    """Counts stuck robot-steps (by state and by cell), grips and round trips of one trial.

    Call :meth:`start` before the first step and :meth:`after_step` after every step; read
    :meth:`period_stuck_share` at each time-series sample and :meth:`summary` at the end.
    """

    #: What a checkpoint saves (``epuck_swarm.state``): the last step's poses and items,
    #: every count, the round trips so far; the counts by state name and by cell as keys
    #: and counts.
    CHECKPOINT_STATE = (
        Field("xy", "float64", (N_ROBOTS, 2), attr="_xy"),
        Field("carried", "int64", (N_ROBOTS,), attr="_carried"),
        *(Field(n, "int64") for n in ("asked", "stuck", "grips", "failed_grips", "pickups")),
        Field("robot_steps", "int64"),
        Field("period", "int64", (2,), attr="_period"),
        Field("trip_start", "int64", (N_ROBOTS,), attr="_trip_start"),
        Field("picked_at", "int64", (N_ROBOTS,), attr="_picked_at"),
        Field("gripping", "bool", (N_ROBOTS,), attr="_gripping"),
        Field("trips_out", "int64", ("trips",)),
        Field("trips_home", "int64", ("trips",)),
        Field("asked_states", "str", ("asked_states",)),
        Field("asked_by_state", "int64", ("asked_states",)),
        Field("stuck_states", "str", ("stuck_states",)),
        Field("stuck_by_state", "int64", ("stuck_states",)),
        Field("stuck_cells", "int64", ("stuck_cells",)),
        Field("stuck_counts", "int64", ("stuck_cells",)),
    )
    #: The counters, saved as their keys and counts: (attribute, keys field, counts field).
    _COUNTERS = (
        ("asked_by_state", "asked_states", "asked_by_state"),
        ("stuck_by_state", "stuck_states", "stuck_by_state"),
        ("stuck_cells", "stuck_cells", "stuck_counts"),
    )
    _CUSTOM = tuple(name for _, keys, counts in _COUNTERS for name in (keys, counts))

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
        self._gripping: np.ndarray | None = None  # robots in an open grip attempt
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
        self._gripping = np.zeros(n, dtype=bool)
        self._picked_at = np.full(n, -1, dtype=np.int64)

    def resume(self, trial: Trial) -> None:
        """Instead of :meth:`start`, for a meter laid over a checkpoint of ``trial``."""
        self._size = int(trial.world.size)
        self._carried = np.asarray(self._carried, dtype=np.asarray(trial.backend.carried()).dtype)

    def checkpoint_state(self) -> dict[str, Any]:
        """The declared state (``CHECKPOINT_STATE``)."""
        out = state.read(self, state.plain(self.CHECKPOINT_STATE, *self._CUSTOM))
        for attr, keys, counts in self._COUNTERS:
            counter = getattr(self, attr)
            out[keys], out[counts] = list(counter), list(counter.values())
        return out

    def restore_state(self, values: dict[str, Any]) -> None:
        """Lay a checkpoint's state over this fresh meter."""
        state.write(self, state.plain(self.CHECKPOINT_STATE, *self._CUSTOM), values)
        for attr, keys, counts in self._COUNTERS:
            pairs = zip(values[keys].tolist(), values[counts].tolist(), strict=True)
            setattr(self, attr, Counter(dict(pairs)))

    def after_step(self, trial: Trial, cols: SwarmColumns) -> None:
        """Count the step just done; ``cols`` are the swarm's state columns after it.

        One compiled pass (:func:`_count_step`) over the robots counts the stuck ones and
        the grip attempts; the round trips are counted only on a step an item changed hands.
        """
        assert self._xy is not None and self._carried is not None, "start() comes first"
        assert self._gripping is not None  # set by start()
        b = trial.backend
        pose = np.asarray(b.poses())
        carried = np.asarray(b.carried())
        n = pose.shape[0]
        self.robot_steps += n
        cmd = commands_of(trial)
        if len(cmd) == n:
            names = cols.state_names
            asked_by, stuck_by, cells, n_asked, grips, failed, gripping = _count_step(
                pose,
                self._xy,
                cmd.heading,
                cmd.speed,
                cmd.wheeled,
                cmd.wheels,
                cmd.grip,
                cols.state,
                len(names),
                self._carried,
                carried,
                self._gripping,
                STUCK_DISTANCE**2,
                self._size,
            )
            n_stuck = cells.shape[0]
            self.asked += n_asked
            self.stuck += n_stuck
            self._period[0] += n_asked
            self._period[1] += n_stuck
            _add_counts(self.asked_by_state, asked_by, names)
            if n_stuck:
                _add_counts(self.stuck_by_state, stuck_by, names)
                self.stuck_cells.update(cells.tolist())
            self.grips += grips
            self.failed_grips += failed
            self._gripping = gripping
        disabled = getattr(b, "disabled", None)
        self._trips(trial.t, carried, np.zeros(n, bool) if disabled is None else disabled)
        self._xy = pose[:, :2].copy()
        self._carried = carried.copy()

    def _trips(self, t: int, carried: np.ndarray, disabled: np.ndarray) -> None:
        assert self._picked_at is not None and self._trip_start is not None  # set by start()
        before = self._carried
        assert before is not None  # set by start()
        # most steps nobody picks or drops
        if before.shape == carried.shape and same(before, carried):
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

    def _open_grips(self) -> int:
        """Attempts still going on: at the trial's end they took nothing, so they failed."""
        return 0 if self._gripping is None else int(np.count_nonzero(self._gripping))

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
            "failed_grips": self.failed_grips + self._open_grips(),
            "round_trips": len(home),
            "round_trip_steps": _mean([a + b for a, b in zip(out_, home, strict=True)]),
            "trip_out_steps": _mean(out_),
            "trip_home_steps": _mean(home),
            "stuck_cells": [c for c, _ in cells],
            "stuck_counts": [k for _, k in cells],
        }
