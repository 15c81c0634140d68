"""Fault injection (algorithms.md §9 robustness): robots destroyed mid-run and robots made faulty.

What a faulty robot is, and which roles can be singled out for destruction, each algorithm
declares in its ``ControllerSpec.faults`` (:class:`~epuck_swarm.registry.FaultHooks`); this
module names no algorithm.

The ``faults`` parameter section (``--param faults.destroy_fraction=0.3``, design factor
``"param.faults.destroy_fraction"``) applies to every algorithm. Sensor and odometry noise are
the engine parameters ``sensors.proximity_noise`` and ``physics.odometry_noise``.

Every fault draw comes from the run's FAULTS stream, split in two (which robots are faulty
scouts, which robots are destroyed), so adding one kind of fault never changes the robots
picked for the other, and a fault-free run draws nothing.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Annotated, Any

import numpy as np

from . import registry
from .contract import STOP, Action, Kind, Perception
from .seeding import FAULTS, stream
from .state import GENERATOR, Field
from .swarm import columns_of
from .validation import at_least, between, check, one_of

if TYPE_CHECKING:
    from .swarm import SwarmColumns
    from .trial import Trial

SECTION = "faults"

#: The ``destroy_target`` values every algorithm has: all robots, or an item type.
ANY, ITEM_TYPES = "any", ("P", "NP")


def destroy_targets() -> tuple[str, ...]:
    """Every ``destroy_target``: ``any``, each controller's declared roles, ``P``, ``NP``.

    A role is allowed with any algorithm (it matches no robot of an algorithm without that
    role), so one design can cross ``destroy_target`` with every algorithm.
    """
    roles = [r for spec in registry.specs() for r in spec.faults.targets]
    return (ANY, *dict.fromkeys(roles), *ITEM_TYPES)


#: The state and role a destroyed robot reports to observers (recorder shares).
DESTROYED = "destroyed"


@dataclass(frozen=True)
class Faults:
    """The faults of a run (all off by default: the source's fault-free swarm).

    Attributes:
        destroy_fraction: the fraction of the swarm destroyed at ``destroy_step``:
            round(destroy_fraction x n) robots, drawn at random from the robots matching
            ``destroy_target`` at that step (all of them if fewer match). 0 destroys none.
        destroy_step: the step after which the robots are destroyed (0: before the first
            step). 5000 (the middle of the source's 10,000-step trial).
        destroy_target: which robots may be destroyed: ``any``; a role some controller
            declares as a target (``FaultHooks.targets``; an algorithm without that role
            has no robot to destroy); ``P`` or ``NP`` (robots whose item type is that kind at
            that step).
        faulty_scout_fraction: the fraction of the swarm, round(f x n) robots drawn at the
            start, made faulty by the algorithm's ``FaultHooks.make_faulty`` (a scout whose
            site-quality measurement always reads mu = 1, say, so that it advertises every
            site it finds; the name is that first use's). For an algorithm without the hook
            it changes nothing. 0 is none.
    """

    destroy_fraction: Annotated[float, between(0, 1)] = 0.0
    destroy_step: Annotated[int, at_least(0, unit="steps")] = 5000
    # a role is looked up only when named: that imports every controller's module
    destroy_target: Annotated[str, one_of(ANY, *ITEM_TYPES, full=destroy_targets)] = "any"
    faulty_scout_fraction: Annotated[float, between(0, 1)] = 0.0

    def __post_init__(self):
        check(self, SECTION)

    @property
    def active(self) -> bool:
        """Whether this run has any fault to inject."""
        return self.destroy_fraction > 0 or self.faulty_scout_fraction > 0


class Destroyed:
    """What stands in for a destroyed robot's controller: it never acts again.

    Observers read ``state`` and ``role`` as ``destroyed`` and ``item_type`` as NOTHING, so
    recorder shares show the losses and tau(t) counts only the robots still working.

    Args:
        was: the controller the robot had (kept for inspection).
    """

    state = DESTROYED
    role = DESTROYED
    item_type = Kind.NOTHING

    def __init__(self, was: Any):
        self.was = was

    def act(self, perception: Perception | None) -> Action:
        """A destroyed robot does nothing (the trial never calls this; for safety)."""
        return STOP


def _matches(cols: SwarmColumns, target: str) -> np.ndarray:
    """``(n,)`` the robots not destroyed that ``target`` names."""
    alive = ~cols.destroyed
    if target == ANY:
        return alive
    if target in ITEM_TYPES:
        return alive & (cols.item_type == int(Kind[target]))
    return alive & (cols.role == cols.code_of("role", target))


class FaultInjector:
    """The observer that applies a run's :class:`Faults` (added by ``Trial.build``).

    Args:
        faults: what to inject.
        seed: the run's seed; the FAULTS stream is drawn from it.

    Attributes:
        destroyed: ids of the robots destroyed (in the order drawn).
        faulty: ids of the robots made faulty (none for an algorithm without the hook).
    """

    #: What a checkpoint saves (``epuck_swarm.state``); ``faults`` comes from the (perhaps
    #: branched) configuration.
    CHECKPOINT_STATE = (
        Field("faulty_rng", GENERATOR, attr="_faulty_rng"),
        Field("destroy_rng", GENERATOR, attr="_destroy_rng"),
        Field("destroyed", "int64", ("destroyed",)),
        Field("faulty", "int64", ("faulty",)),
        Field("done", "bool", attr="_done"),
    )

    def __init__(self, faults: Faults, seed: int):
        self.faults = faults
        self._faulty_rng, self._destroy_rng = stream(seed, FAULTS).spawn(2)
        self.destroyed: list[int] = []
        self.faulty: list[int] = []
        self._done = False

    def start(self, trial: Trial) -> None:
        """Make the faulty robots faulty; destroy at once if ``destroy_step`` is 0."""
        n = len(trial.controllers)
        k = int(round(self.faults.faulty_scout_fraction * n))
        make_faulty = trial.plan.controller.faults.make_faulty
        if k and make_faulty is not None:
            chosen = sorted(self._faulty_rng.choice(n, size=k, replace=False).tolist())
            for i in chosen:
                if trial.program is not None:
                    trial.program.make_faulty(i)  # type: ignore[attr-defined]
                else:
                    make_faulty(trial.controllers[i])
                self.faulty.append(i)
        if self.faults.destroy_step == 0:
            self._destroy(trial)

    def after_step(self, trial: Trial) -> None:
        """Destroy the chosen robots after step ``destroy_step``."""
        if not self._done and trial.t >= self.faults.destroy_step:
            self._destroy(trial)

    def finish(self, trial: Trial) -> None:
        """Nothing to do at the end."""

    def _destroy(self, trial: Trial) -> None:
        self._done = True
        f = self.faults
        n = len(trial.controllers)
        k = int(round(f.destroy_fraction * n))
        if not k:
            return
        pool = np.flatnonzero(_matches(columns_of(trial), f.destroy_target)).tolist()
        k = min(k, len(pool))
        if not k:
            return
        picks = self._destroy_rng.choice(len(pool), size=k, replace=False).tolist()
        ids = [pool[j] for j in picks]
        trial.disable(ids)
        self.destroyed.extend(ids)

    def log(self) -> dict[str, Any]:
        """What was injected, for the result row."""
        return {
            "destroyed": sorted(self.destroyed),
            "destroyed_count": len(self.destroyed),
            "faulty_scouts": list(self.faulty),
            "faulty_scout_count": len(self.faulty),
        }
