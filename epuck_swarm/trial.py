"""The trial loop: build a backend and a swarm from a World and a seed, step, observe."""

from __future__ import annotations

import gc
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Protocol

import numpy as np

from . import registry
from .backends import Backend, make_backend
from .contract import ITEM_KINDS, STOP, Action, Controller, Kind, Perception
from .faults import Destroyed, FaultInjector
from .plan import Plan, resolve
from .recorder import Recorder
from .runspec import RunSpec
from .seeding import SWARM, robot_streams, stream
from .state import N_ROBOTS, Field
from .swarm import Commands, SwarmColumns, SwarmProgram
from .world import World

#: Container objects allocated between two runs of the cycle collector's youngest
#: generation while a trial runs (Python's default is 700). A step builds thousands of small
#: tuples (Perceptions, camera detections, actions) that die young by reference counting;
#: at the default the collector ran several times a step and took 12 % of a 50-robot
#: continuous step (docs/continuous.md, "Where a step goes").
COLLECT_EVERY = 10_000


@contextmanager
def paced_collector() -> Iterator[None]:
    """Run the cycle collector less often while a trial steps (:data:`COLLECT_EVERY`)."""
    old = gc.get_threshold()
    gc.set_threshold(max(old[0], COLLECT_EVERY), *old[1:])
    try:
        yield
    finally:
        gc.set_threshold(*old)


#: The sparse map of stuck robot-steps per cell in ``TrialResult.motion`` (heat maps).
MAP_KEYS = ("stuck_cells", "stuck_counts")


class Observer(Protocol):
    """Something that watches a trial (recorder, viewer, fault injector)."""

    def start(self, trial: Trial) -> None:
        """Called once before the first step."""

    def after_step(self, trial: Trial) -> None:
        """Called after every step; ``trial.t`` is the number of steps done."""

    def finish(self, trial: Trial) -> None:
        """Called once after the last step."""


@dataclass
class Trial:
    """A running trial: its plan (world, engine, swarm), body (backend), minds and clock."""

    plan: Plan
    backend: Backend
    controllers: list[Controller]
    t: int = 0
    actions: Sequence[Action] = ()
    observers: list[Observer] = field(default_factory=list)
    controller_seconds: float = 0.0
    observer_seconds: float = 0.0
    #: Observers restored from a checkpoint: already started, so :meth:`run` starts only
    #: the others.
    restored: list[Observer] = field(default_factory=list)
    #: The swarm program deciding for every robot (the swarm path), or None (the per-robot
    #: path: ``controllers`` decide); with a program, ``controllers`` are read-only views.
    program: SwarmProgram | None = None
    #: This step's actions as columns (the swarm path's; built from ``actions`` on demand).
    commands: Commands | None = None
    _columns: SwarmColumns | None = field(default=None, repr=False)

    #: What a checkpoint saves of the trial itself (``epuck_swarm.state``): the clock and
    #: which robots are destroyed (their controllers wrapped in ``Destroyed``).
    CHECKPOINT_STATE: ClassVar[tuple[Field, ...]] = (
        Field("t", "int64"),
        Field("destroyed", "bool", (N_ROBOTS,)),
    )

    @property
    def spec(self) -> RunSpec:
        """What was asked (``plan.spec``); what runs is ``plan``."""
        return self.plan.spec

    @property
    def seed(self) -> int:
        """The run's seed."""
        return self.plan.seed

    @property
    def world(self) -> World:
        """The world the trial started from."""
        return self.plan.world

    @classmethod
    def build(
        cls,
        plan: Plan | RunSpec,
        seed: int | None = None,
        world: World | None = None,
        observers: Sequence[Observer] = (),
        n_robots: int | None = None,
        *,
        per_robot: bool = False,
    ) -> Trial:
        """The trial of ``plan``: its backend, its swarm, its observers (a fault injector).

        Given a RunSpec instead, it is resolved first with ``seed`` (and ``world`` and
        ``n_robots``, as :func:`epuck_swarm.plan.resolve` takes them): ``Trial.build(spec,
        seed)`` is ``Trial.build(resolve(spec, seed))``.

        An algorithm with a swarm program (``ControllerSpec.program``) takes the swarm path
        unless ``per_robot`` (both give the same run; the per-robot path is the reference
        the tests hold the program to).
        """
        if isinstance(plan, RunSpec):
            if seed is None:
                raise TypeError("Trial.build(spec, seed): a RunSpec needs a seed")
            plan = resolve(plan, seed, world=world, n_robots=n_robots)
        elif seed is not None or world is not None or n_robots is not None:
            raise TypeError("Trial.build(plan): a plan already holds its seed, world and swarm")
        n = plan.n_robots
        cspec = plan.controller
        backend = make_backend(plan.backend, plan.world, plan.engine, n, plan.seed, cspec.senses)
        item_types = registry.initial_item_types(n, plan.tau, stream(plan.seed, SWARM))
        program = None
        if cspec.program is not None and not per_robot and hasattr(backend, "sense_arrays"):
            program = cspec.program(plan.controller_params, item_types, robot_streams(plan.seed, n))
            controllers: list[Controller] = list(program.robots())
        else:
            controllers = cspec.build_swarm(
                plan.controller_params, item_types, robot_streams(plan.seed, n)
            )
        observers = list(observers)
        if cspec.observers is not None:
            observers.extend(cspec.observers(controllers))
        if plan.faults.active and not any(isinstance(o, FaultInjector) for o in observers):
            observers.append(FaultInjector(plan.faults, plan.seed))
        return cls(plan, backend, controllers, observers=observers, program=program)

    def step(self) -> None:
        """One source step: sense, decide, act (:meth:`sense`, the controllers, :meth:`apply`).

        On the swarm path: the backend's senses as arrays, the program's decision as
        columns, :meth:`apply_columns`. Controllers that decide every physics tick
        (``ControllerSpec.decides = "tick"``) sense and act ``physics.ticks_per_step``
        times in a step, one tick each (:meth:`_tick_step`).
        """
        program = self.program
        if program is not None:
            senses = self.backend.sense_arrays()  # type: ignore[attr-defined]
            t0 = time.perf_counter()
            program.ensure_draws(senses)
            commands = program.decide(senses)
            self.controller_seconds += time.perf_counter() - t0
            self.apply_columns(commands)
            return
        if self._per_tick:
            self._tick_step()
            return
        self.apply(self._decide(self.backend.sense()))

    def _decide(self, perceptions: Sequence[Perception | None]) -> list[Action]:
        t0 = time.perf_counter()
        actions = [
            STOP if p is None else c.act(p)  # None: a destroyed robot
            for c, p in zip(self.controllers, perceptions, strict=True)
        ]
        self.controller_seconds += time.perf_counter() - t0
        return actions

    @property
    def _per_tick(self) -> bool:
        return self.plan.controller.decides == "tick"

    def _tick_step(self) -> None:
        """A step of tick-rate controllers: sense, decide and move one tick at a time.

        The observers then see the step as one: its actions merged (:func:`merge_actions`).
        """
        backend = self.backend
        ticks = self.plan.engine.physics.ticks_per_step
        taken = []
        for _ in range(ticks):
            actions = self._decide(backend.sense())
            backend.step(actions, ticks=1)  # type: ignore[call-arg]
            taken.append(actions)
        self._observe(merge_actions(taken))

    def sense(self) -> list[Perception | None]:
        """This step's Perceptions (None for a destroyed robot), for actions chosen outside.

        The first half of a step driven from outside, such as a learning environment's
        (``epuck_swarm.envs``): sense, let something else decide, then :meth:`apply`. Call
        it once per step: sensing delivers last step's broadcasts and draws sensor noise.
        """
        return self.backend.sense()

    def apply(self, actions: Sequence[Action]) -> None:
        """The second half of a step: carry out one action per robot, then the observers.

        Args:
            actions: one per robot, destroyed ones included (theirs is ignored).
        """
        self.backend.step(actions)
        self._observe(actions)

    def apply_columns(self, commands: Commands) -> None:
        """:meth:`apply` for actions as columns (the swarm path)."""
        self.backend.step_columns(commands)  # type: ignore[attr-defined]
        self._observe((), commands)

    def _observe(self, actions: Sequence[Action], commands: Commands | None = None) -> None:
        """The step is done: count it and show it to the observers."""
        self.actions = actions
        self.commands = commands
        self.t += 1
        self._columns = None
        t1 = time.perf_counter()
        for obs in self.observers:
            obs.after_step(self)
        self.observer_seconds += time.perf_counter() - t1

    def step_commands(self) -> Commands:
        """This step's actions as columns, whichever path took it (observers read these)."""
        if self.commands is None:
            self.commands = Commands.of(self.actions, None)
        return self.commands

    def columns(self) -> SwarmColumns:
        """The swarm's state, role and item-type columns now (observers read these)."""
        if self._columns is None:
            self._columns = (
                self.program.columns()
                if self.program is not None
                else SwarmColumns.of(self.controllers)
            )
        return self._columns

    def start(self) -> None:
        """Start the observers, as :meth:`run` does before its first step (call it once).

        For a trial stepped by hand (:meth:`sense` and :meth:`apply`, or :meth:`step`);
        observers restored from a checkpoint are already started and are left alone.
        """
        self.check_items()
        started = {id(o) for o in self.restored}
        for obs in self.observers:
            if id(obs) not in started:
                obs.start(self)

    def finish(self) -> None:
        """Finish the observers, as :meth:`run` does after its last step."""
        self.check_items()
        for obs in self.observers:
            obs.finish(self)

    def run(
        self, progress=None, checkpoint_every: int = 0, checkpoints: Path | None = None
    ) -> TrialResult:
        """Run to ``plan.steps`` and return the result (the recorder is added if missing).

        Args:
            progress: called with 1 after every step (a progress bar).
            checkpoint_every: write a checkpoint every this many steps (0: never) into
                ``checkpoints``, and go on from the trial rebuilt from it
                (:meth:`checkpoint`).
            checkpoints: the checkpoint directory.
        """
        if not any(isinstance(o, Recorder) for o in self.observers):
            self.observers.insert(0, Recorder(self.plan.record_every))
        if checkpoint_every:  # a part that cannot be saved fails now, not at the first one
            from . import checkpoint

            checkpoint.check_saveable(self)
        t0 = time.perf_counter()
        every = self.plan.record_every
        self.start()
        with paced_collector():
            while self.t < self.plan.steps:
                self.step()
                if self.t % every == 0:
                    self.check_items()
                if checkpoint_every and self.t % checkpoint_every == 0 and self.t < self.plan.steps:
                    assert checkpoints is not None
                    self.checkpoint(checkpoints, every=checkpoint_every)
                if progress is not None:
                    progress(1)
        self.finish()
        # after the loop: a checkpoint rebuilds the recorder with the rest of the trial
        recorder = next(o for o in self.observers if isinstance(o, Recorder))
        return TrialResult.of(self, recorder, time.perf_counter() - t0)

    def checkpoint(self, directory: Path, every: int = 0) -> Path:
        """Write ``directory/step_<t>.ckpt`` and go on as the trial rebuilt from it.

        ``every`` is the cadence the run writes checkpoints at (0: this one alone), recorded
        in the file so that a run resumed from it rebuilds at the same steps.

        The trial continues on exactly what a resumed trial continues on (the state read
        back from the bytes just written, laid over a trial built afresh), so that a run
        resumed from any of its checkpoints is the same run (``epuck_swarm.checkpoint``).
        Observers that are not checkpointed (a viewer, painters) carry on. A backend whose
        restored state is its state exactly (``CHECKPOINT_EXACT``: the grid) goes on as it
        is.
        """
        from . import checkpoint

        path, data = checkpoint.save(self, directory, every=every)
        if getattr(type(self.backend), "CHECKPOINT_EXACT", False):
            return path  # nothing but caches would be rebuilt: going on is the same run
        new = checkpoint.continued(self, checkpoint.parse(data, path))
        self.backend, self.controllers = new.backend, new.controllers
        self.program, self._columns = new.program, None
        self.observers, self.restored = new.observers, new.restored
        return path

    def checkpoint_state(self) -> dict[str, Any]:
        """The declared state (``CHECKPOINT_STATE``)."""
        return {"t": self.t, "destroyed": [isinstance(c, Destroyed) for c in self.controllers]}

    def restore_state(self, values: dict[str, Any]) -> None:
        """Set the clock and wrap the destroyed robots' (restored) controllers."""
        self.t = values["t"]
        for i in np.flatnonzero(values["destroyed"]).tolist():
            self.controllers[i] = Destroyed(self.controllers[i])
        self._columns = None

    def check_items(self) -> None:
        """Assert that no item was lost or duplicated (``ItemLedger.check``), now.

        :meth:`run` calls it at the start, at every record sample and at the end, so a
        broken task rule fails the run that broke it instead of skewing its results. It
        counts the lattice once (``world_counts``) and the carried items once: about 1.4 ms
        at Lambda = 500 on the grid (whose step takes 7 ms with 100 robots), 0.1 % of a run
        sampled every 200 steps, 0.005 % on the continuous backend
        (``tests/test_reliability.py`` holds it under 1 %).
        """
        b = self.backend
        b.ledger.check(b.world_counts())
        carried = np.asarray(b.carried())
        for k in ITEM_KINDS:
            held = int(np.count_nonzero(carried == int(k)))
            if held != b.ledger.carried[k]:
                raise AssertionError(
                    f"item accounting broken for {k.name}: robots carry "
                    f"{held}, the ledger says {b.ledger.carried[k]}"
                )

    def disable(self, ids: Sequence[int]) -> None:
        """Destroy robots (fault injection): the backend stops sensing and moving them.

        Their controllers are replaced by :class:`~epuck_swarm.faults.Destroyed`, which
        observers see as state and role ``destroyed``; robot indices stay the same.
        """
        self.backend.disable(ids)
        self._columns = None
        if self.program is not None:
            self.program.disable(ids)
        for i in ids:
            if not isinstance(self.controllers[i], Destroyed):
                self.controllers[i] = Destroyed(self.controllers[i])

    def robots(self) -> Any:
        """The robots now, one row each, as a pandas DataFrame (imports pandas).

        Columns: ``robot`` (its index), ``x``, ``y`` (true position, cells from the arena's
        south-west corner), ``heading`` (rad), ``carrying`` (the carried item's kind: P, NP
        or NOTHING), ``state``, ``role`` and ``item_type`` (what its controller reports),
        and ``destroyed``.
        """
        import pandas as pd

        poses = np.asarray(self.backend.poses())
        carried = np.asarray(self.backend.carried())
        return pd.DataFrame(
            {
                "robot": np.arange(len(self.controllers)),
                "x": poses[:, 0],
                "y": poses[:, 1],
                "heading": poses[:, 2],
                "carrying": [Kind(int(k)).name for k in carried],
                "state": [c.state for c in self.controllers],
                "role": [c.role for c in self.controllers],
                "item_type": [Kind(c.item_type).name for c in self.controllers],
                "destroyed": np.asarray(self.backend.disabled, dtype=bool),
            }
        )

    @property
    def tau(self) -> float:
        """The specialization ratio: the fraction of working robots whose item type is P.

        Destroyed robots are left out (all robots when none is destroyed).
        """
        cols = self.columns()
        alive = ~cols.destroyed
        n = int(np.count_nonzero(alive))
        p = int(np.count_nonzero(alive & (cols.item_type == int(Kind.P))))
        return p / n if n else float("nan")


@dataclass
class TrialResult:
    """The outcome of one run, flat enough to become one Parquet row."""

    algorithm: str
    backend: str
    seed: int
    E_P: float
    E_NP: float
    n_robots: int
    items_P: int
    items_NP: int
    delivered_P: int
    delivered_NP: int
    step_seconds: float
    wall_seconds: float
    series: dict[str, list]
    config: dict[str, Any]
    motion: dict[str, Any] = field(default_factory=dict)
    measures: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def of(cls, trial: Trial, recorder: Recorder, wall: float) -> TrialResult:
        """Collect a finished trial's result."""
        led = trial.backend.ledger
        extra: dict[str, Any] = {}
        injector = next((o for o in trial.observers if isinstance(o, FaultInjector)), None)
        if injector is not None:
            extra["fault_log"] = injector.log()
        return cls(
            algorithm=trial.plan.algorithm,
            backend=trial.plan.backend,
            seed=trial.seed,
            E_P=led.efficiency(Kind.P),
            E_NP=led.efficiency(Kind.NP),
            n_robots=trial.backend.n_robots,
            items_P=led.initial[Kind.P],
            items_NP=led.initial[Kind.NP],
            delivered_P=led.delivered[Kind.P],
            delivered_NP=led.delivered[Kind.NP],
            step_seconds=trial.backend.step_seconds,
            wall_seconds=wall,
            series=recorder.series,
            config=trial.plan.record() | extra,
            motion=recorder.motion.summary(),
            measures=_measures(trial),
        )

    def final(self) -> dict[str, Any]:
        """The per-run summary used in JSON output (the stuck map is left to result rows)."""
        motion = {k: v for k, v in self.motion.items() if k not in MAP_KEYS}
        return {
            "seed": self.seed,
            "E_P": self.E_P,
            "E_NP": self.E_NP,
            "delivered_P": self.delivered_P,
            "delivered_NP": self.delivered_NP,
            "items_P": self.items_P,
            "items_NP": self.items_NP,
            "n_robots": self.n_robots,
            "wall_seconds": self.wall_seconds,
            **motion,
            **self.measures,
        }


def merge_actions(ticks: Sequence[Sequence[Action]]) -> list[Action]:
    """A step's actions, one per robot, from the actions of each of its ticks.

    What the step's observers read of a robot that decided every tick: its last tick's
    action, with the wheel speeds of its last tick that turned a wheel (so a robot that
    drove during the step asked to move), the first grip it asked for, a release if it
    asked for one, and its last broadcast.
    """
    out = list(ticks[-1])
    for i, last in enumerate(out):
        grip, release, broadcast, wheels = last.grip, last.release, last.broadcast, last.wheels
        for actions in ticks:
            a = actions[i]
            if grip is Kind.NOTHING and a.grip is not Kind.NOTHING:
                grip = a.grip
            release = release or a.release
            if a.broadcast is not None:
                broadcast = a.broadcast
            if a.wheels is not None and any(a.wheels):
                wheels = a.wheels
        if (grip, release, broadcast, wheels) != (
            last.grip,
            last.release,
            last.broadcast,
            last.wheels,
        ):
            out[i] = last._replace(grip=grip, release=release, broadcast=broadcast, wheels=wheels)
    return out


def _measures(trial: Trial) -> dict[str, Any]:
    """The run totals the algorithm declares (``ControllerSpec.measures``)."""
    if trial.program is not None:
        return dict(trial.program.measures())
    spec = trial.plan.controller
    if spec.measures is None:
        return {}
    return dict(spec.measures([getattr(c, "was", c) for c in trial.controllers]))


def run_one(
    spec: RunSpec | Plan,
    seed: int | None = None,
    observers: Sequence[Observer] = (),
    progress=None,
) -> TrialResult:
    """Build and run one trial (of a plan, or of a RunSpec resolved with ``seed``)."""
    return Trial.build(spec, seed, observers=observers).run(progress)
