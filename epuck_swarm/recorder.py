"""The recorder: efficiencies, tau(t), role and state shares, time budgets and pick-ups."""

from __future__ import annotations

from functools import lru_cache
from typing import TYPE_CHECKING, Any

import numpy as np
from numba import njit

from epuck_swarm.worlds.accessible import accessible

from . import registry, state
from .contract import ITEM_KINDS, Kind
from .motion import EMPTY, MotionMeter, same
from .state import N_ROBOTS, RAGGED, Field
from .swarm import columns_of

if TYPE_CHECKING:
    from .swarm import SwarmColumns
    from .trial import Trial

#: The state of a robot destroyed by fault injection (``epuck_swarm.faults.DESTROYED``).
DESTROYED = "destroyed"

#: The pick-up columns, parallel lists with one entry per pick-up (not per sample).
PICKUP_KEYS = ("pickup_t", "pickup_robot", "pickup_kind", "pickup_x", "pickup_y")


@lru_cache(maxsize=64)
def _state_mask(names: tuple[str, ...], chosen: frozenset[str]) -> np.ndarray:
    """``(len(names),)`` which state codes are among ``chosen`` (read-only)."""
    mask = np.array([name in chosen for name in names], dtype=np.bool_)
    mask.setflags(write=False)
    return mask


@njit(cache=True, nogil=True)
def _budget_step(
    state, role, waiting, recruiting, walk, recruited_to, recruited_from, recruits, were
):  # pragma: no cover
    """One step of the time budgets in one pass over the robots.

    A recruit walks (state ``walk``) to a site since its role turned from ``recruited_from``
    to ``recruited_to``: it stays one while it walks (``recruits``: last step's recruits,
    ``were``: whose role was ``recruited_from`` after the last step).

    Returns:
        ``(waiting, recruiting, recruits, were)``: robots in a waiting state, robots
        recruiting (a recruiting state, or a recruit), this step's recruits and ``were``.
    """
    n = state.shape[0]
    n_waiting = 0
    n_recruiting = 0
    now = np.empty(n, dtype=np.bool_)
    now_were = np.empty(n, dtype=np.bool_)
    for i in range(n):
        s = state[i]
        if waiting[s]:
            n_waiting += 1
        if recruiting[s]:
            n_recruiting += 1
        walking = s == walk
        now[i] = walking and (recruits[i] or (role[i] == recruited_to and were[i]))
        if now[i]:
            n_recruiting += 1
        now_were[i] = role[i] == recruited_from
    return n_waiting, n_recruiting, now, now_were


def _share(part: int, whole: int) -> float:
    return part / whole if whole else float("nan")


class Recorder:
    """Samples the swarm at t = 0, every ``every`` steps and at the last step.

    ``series`` maps a column to a list. One entry per sample:

    - ``t``, ``E_P``, ``E_NP``;
    - ``tau``: tau(t) over all robots not destroyed (the algorithms.md §10 default);
    - ``tau_active``: tau(t) over the active robots only, those neither in one of the
      algorithm's ``waiting`` states (``ControllerSpec.waiting``: idle at the sink, the item
      type not acted on) nor destroyed (NaN when none is active); equal to ``tau`` for
      algorithms without waiting and runs without faults;
    - ``state:<name>`` and ``role:<name>``: the share of robots in each state and role seen
      so far (0 where empty);
    - for algorithms that declare a ``ControllerSpec.recruitment`` (algorithms.md §7 behavioural
      measures), over the steps so far:

      - ``t_wait``: the mean over robots of the share of steps spent waiting;
      - ``t_recruitment``: the mean share of steps spent recruiting, where a robot is
        recruiting while it is in one of the declared recruiting states (the recruiter)
        and while, having been recruited, it walks to the advertised site (the recruit: its
        steps in the walk state from the step its role turns from the declared role before
        recruitment to the one after, until it first leaves that state);
      - ``t_wait_per_item`` and ``t_recruitment_per_item``: the robot-steps spent waiting
        and recruiting per item delivered (P and NP; NaN before the first delivery).

    - ``stuck_share``: the share of the robot-steps since the previous sample in which a robot
      asked to move and did not (:mod:`epuck_swarm.motion`; NaN at t = 0).

    The run's totals of stuck robot-steps, grips, pick-ups and round trips are in
    :attr:`motion` (:meth:`~epuck_swarm.motion.MotionMeter.summary`).

    One entry per pick-up, in parallel lists (a robot's carried item going from nothing to a
    kind between two steps): ``pickup_t`` (the step), ``pickup_robot``, ``pickup_kind``
    (the Kind value) and ``pickup_x``, ``pickup_y``, the robot's true position (cells).

    Pick-ups and time budgets are updated after every step; they cost one ``carried()``
    array per step (numpy) and, with time budgets, one read of each robot's role.
    """

    #: What a checkpoint saves (``epuck_swarm.state``): every series column (its name,
    #: whether it holds integers, its values, the pick-up columns' as long as they are)
    #: and the running counts; what the algorithm declares comes back by :meth:`resume`.
    CHECKPOINT_STATE = (
        Field("columns", "str", ("columns",)),
        Field("integer", "bool", ("columns",)),
        Field("series", "float64", ("columns", RAGGED)),
        Field("last", "int64", attr="_last"),
        Field("carried", "int64", (N_ROBOTS,), attr="_carried"),
        Field("waited", "int64", attr="_waited"),
        Field("recruiting", "int64", attr="_recruiting"),
        Field("recruits", "bool", ("budget_robots",), attr="_recruits"),
        Field("were_recruitable", "bool", ("budget_robots",), attr="_were_recruitable"),
    )
    _SERIES = ("columns", "integer", "series")

    def __init__(self, every: int = 200):
        self.every = every
        self.series: dict[str, list] = {
            "t": [],
            "E_P": [],
            "E_NP": [],
            "tau": [],
            "tau_active": [],
            "stuck_share": [],
        }
        #: Stuck robots, grips and round trips over the whole run.
        self.motion = MotionMeter()
        self.series.update({k: [] for k in PICKUP_KEYS})
        self._last = -1
        self._carried: np.ndarray | None = None
        self._budgets: registry.Recruitment | None = None  # the algorithm's, when it has one
        self._waiting: frozenset[str] = frozenset()
        self._inactive: frozenset[str] = frozenset({DESTROYED})
        self._waited = 0  # robot-steps spent waiting so far
        self._recruiting = 0  # robot-steps spent recruiting so far
        #: Robots walking to a site they were danced to.
        self._recruits = np.zeros(0, dtype=np.bool_)
        #: Robots whose role was the recruits' role before recruitment, after the last step.
        self._were_recruitable = np.zeros(0, dtype=np.bool_)

    def start(self, trial: Trial) -> None:
        """Take the t = 0 sample and the initial carried items and states."""
        self._carried = np.asarray(trial.backend.carried()).copy()
        self.motion.start(trial)
        self._declared(trial)
        if self._budgets is not None:
            for key in ("t_wait", "t_recruitment", "t_wait_per_item", "t_recruitment_per_item"):
                self.series[key] = []
            cols = columns_of(trial)
            n = cols.role.size
            self._recruits = np.zeros(n, dtype=np.bool_)
            self._were_recruitable = cols.role == cols.code_of("role", self._budgets.recruited_from)
        self._sample(trial)

    def _declared(self, trial: Trial) -> None:
        """What the algorithm declares to the recorder: waiting states, time budgets."""
        spec = trial.plan.controller
        self._budgets = spec.recruitment
        self._waiting = frozenset(spec.waiting)
        self._inactive = self._waiting | {DESTROYED}

    def resume(self, trial: Trial) -> None:
        """Instead of :meth:`start`, for a recorder laid over a checkpoint of ``trial``."""
        self._declared(trial)
        self._carried = np.asarray(self._carried, dtype=np.asarray(trial.backend.carried()).dtype)
        self.motion.resume(trial)

    def checkpoint_state(self) -> dict[str, Any]:
        """The declared state (``CHECKPOINT_STATE``)."""
        names = list(self.series)
        return {
            **state.read(self, state.plain(self.CHECKPOINT_STATE, *self._SERIES)),
            "columns": names,
            "integer": [all(type(v) is int for v in self.series[k]) for k in names],
            "series": [self.series[k] for k in names],
        }

    def restore_state(self, values: dict[str, Any]) -> None:
        """Lay a checkpoint's state over this fresh recorder."""
        state.write(self, state.plain(self.CHECKPOINT_STATE, *self._SERIES), values)
        self.series = {
            name: [int(v) for v in column] if integer else column
            for name, integer, column in zip(
                values["columns"].tolist(),
                values["integer"].tolist(),
                values["series"],
                strict=True,
            )
        }

    def after_step(self, trial: Trial) -> None:
        """Detect pick-ups, count time budgets, and sample on the period."""
        self._pickups(trial)
        cols = columns_of(trial)
        self.motion.after_step(trial, cols)
        if self._budgets is not None:
            self._count_budgets(cols)
        if trial.t % self.every == 0:
            self._sample(trial)

    def finish(self, trial: Trial) -> None:
        """Take the final sample if the run did not end on the period."""
        if self._last != trial.t:
            self._sample(trial)

    def _pickups(self, trial: Trial) -> None:
        now = np.asarray(trial.backend.carried())
        before = self._carried
        if before is not None and before.shape == now.shape and not same(before, now):
            picked = np.flatnonzero((before == EMPTY) & (now != EMPTY))
            if picked.size:
                xy = np.asarray(trial.backend.poses())[picked, :2]
                s = self.series
                s["pickup_t"].extend([trial.t] * picked.size)
                s["pickup_robot"].extend(picked.tolist())
                s["pickup_kind"].extend(now[picked].astype(int).tolist())
                s["pickup_x"].extend(xy[:, 0].astype(float).tolist())
                s["pickup_y"].extend(xy[:, 1].astype(float).tolist())
        self._carried = now.copy()

    def _count_budgets(self, cols: SwarmColumns) -> None:
        r = self._budgets
        assert r is not None  # called only for an algorithm that recruits
        waited, recruiting, self._recruits, self._were_recruitable = _budget_step(
            cols.state,
            cols.role,
            _state_mask(cols.state_names, frozenset(self._waiting)),
            _state_mask(cols.state_names, frozenset(r.recruiting)),
            cols.code_of("state", r.walk),
            cols.code_of("role", r.recruited_to),
            cols.code_of("role", r.recruited_from),
            self._recruits,
            self._were_recruitable,
        )
        self._waited += waited
        self._recruiting += recruiting

    def _sample(self, trial: Trial) -> None:
        led = trial.backend.ledger
        s = self.series
        n_before = len(s["t"])
        cols = columns_of(trial)
        n = cols.state.size
        s["t"].append(trial.t)
        s["E_P"].append(led.efficiency(Kind.P))
        s["E_NP"].append(led.efficiency(Kind.NP))
        s["tau"].append(trial.tau)
        s["stuck_share"].append(self.motion.period_stuck_share() if trial.t else float("nan"))
        active = ~np.isin(cols.state, [cols.code_of("state", x) for x in self._inactive])
        active &= ~cols.destroyed
        n_p = int(np.count_nonzero(active & (cols.item_type == int(Kind.P))))
        s["tau_active"].append(_share(n_p, int(np.count_nonzero(active))))
        # The accessible environment (algorithms.md §5): what robots can reach without removing an
        # item, as it changes while items are taken (6 ms at Lambda = 500, once per sample).
        acc = accessible(trial.backend.lattice(), trial.world.sinks)
        for key, value in (
            ("accessible_P", acc.P),
            ("accessible_NP", acc.NP),
            ("accessible_ratio", acc.ratio),
        ):
            s.setdefault(key, []).append(value)
        for prefix, counts in (("state:", cols.counts("state")), ("role:", cols.counts("role"))):
            for name in counts:
                s.setdefault(f"{prefix}{name}", [0.0] * n_before)
            for key in s:
                if key.startswith(prefix):
                    s[key].append(counts.get(key[len(prefix) :], 0) / n if n else 0.0)
        if self._budgets is not None:
            robot_steps = n * trial.t
            delivered = sum(led.delivered[k] for k in ITEM_KINDS)
            s["t_wait"].append(_share(self._waited, robot_steps))
            s["t_recruitment"].append(_share(self._recruiting, robot_steps))
            s["t_wait_per_item"].append(_share(self._waited, delivered))
            s["t_recruitment_per_item"].append(_share(self._recruiting, delivered))
        self._last = trial.t
