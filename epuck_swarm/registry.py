"""Controllers registered by name, what each declares to the engine, and how a swarm is built.

The engine (trial loop, recorder, fault injector, backends) names no algorithm: whatever an
algorithm adds to the measurements, to fault injection or to communication, its
:class:`ControllerSpec` declares, as Mesa's models hand their reporters to the collector.
The built-in controllers are listed in :mod:`epuck_swarm.catalogue` and imported the first
time they are asked for, so this module imports no controller and a controller module can
import it.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import catalogue
from .contract import Controller, Kind
from .errors import ConfigError


@dataclass(frozen=True)
class Recruitment:
    """How an algorithm's robots recruit one another, for the recorder's time budgets.

    A robot recruits while it is in a ``recruiting`` state (the recruiter's side, the honey
    bee's dance) and while, having just been recruited, it walks to the advertised site (the
    recruit's side): from the step its role turns from ``recruited_from`` to ``recruited_to``
    with its state ``walk``, until it first leaves ``walk``.

    Attributes:
        recruiting: the recruiters' states.
        walk: the state a recruit walks to its site in.
        recruited_from: the recruit's role before it accepts.
        recruited_to: its role after it accepts.
    """

    recruiting: tuple[str, ...]
    walk: str
    recruited_from: str
    recruited_to: str


@dataclass(frozen=True)
class FaultHooks:
    """What fault injection means for an algorithm (:mod:`epuck_swarm.faults`).

    Attributes:
        targets: the roles ``faults.destroy_target`` may name for this algorithm's robots
            (besides ``any``, ``P`` and ``NP``, which every algorithm has).
        make_faulty: ``(controller) -> None`` turns one robot's controller faulty (the
            honey bee: its site quality always reads 1, so it dances every P site); None:
            the algorithm has no such fault and ``faults.faulty_scout_fraction`` changes
            nothing.
    """

    targets: tuple[str, ...] = ()
    make_faulty: Callable[[Any], None] | None = None


@dataclass(frozen=True)
class Need:
    """An engine setting a controller needs, to sense what it reads.

    Checked when a run is resolved into its plan (:func:`epuck_swarm.plan.resolve`): a run
    that sets another value is refused in one line naming the setting to add; a run that
    leaves it unset gets it, with a note on stderr, when ``switch`` says the value is a safe
    default for this controller (as the e-puck sensors switch a scenario's grid to the
    continuous backend).

    Attributes:
        setting: the parameter, ``section.name`` of an engine section (``sensors.model``).
        value: the value the controller needs (``epuck``).
        what: what that value gives it, in words for the messages (``raw infrared counts``).
        met_by: ``(controller params) -> bool``: parameters under which the controller does
            without (the Braitenberg avoider scaled to the source's readings in [0, 1]);
            None: none do.
        switch: set the value when the run leaves the setting unset, instead of refusing.
    """

    setting: str
    value: Any
    what: str
    met_by: Callable[[Any], bool] | None = None
    switch: bool = True

    @property
    def flag(self) -> str:
        """The flag that gives the controller what it needs."""
        return f"--param {self.setting}={self.value}"


@dataclass(frozen=True)
class ControllerSpec:
    """A registered controller and what it declares to the engine.

    Attributes:
        name: the id used on the command line and in result files.
        params_type: its frozen parameter dataclass (every field has a default).
        build_swarm: ``(params, item_types, rngs) -> list[Controller]``; ``item_types`` is each
            robot's initial item type (from tau(0)) and ``rngs`` one generator per robot.
        measures: ``(controllers) -> {name: value}``, the run totals this algorithm adds to
            every result (the honey bee's dances and recruits, say), read once at the end of
            a run from every robot's controller, destroyed ones included; None adds nothing.
        states: every ``state`` its robots report (the recorder's ``state:<name>`` shares;
            the controller suite holds a controller to it).
        roles: every ``role`` its robots report (``role:<name>`` shares).
        waiting: the states of a robot idle at the sink, whose item type is not being acted
            on: left out of ``tau_active`` and, with ``recruitment``, counted in ``t_wait``.
        recruitment: how its robots recruit; the recorder then adds the time budgets
            (``t_wait``, ``t_recruitment`` and per item). None: no budgets.
        faults: its fault-injection hooks.
        message_type: the payload type of its broadcasts (``Action.broadcast``, heard as
            ``Message.payload``); None: its robots never broadcast.
        backend_defaults: parameter defaults that differ on one backend, ``{backend:
            {field: value}}``: the dataclass defaults were calibrated on the grid, and a
            body may need another value (the dataclass's docstring gives each one's
            evidence). A run's own parameters override them; ``run --json`` states them in
            its ``config`` as ``backend_defaults``.
        backends: the backends it runs on, or None for every one. A controller that drives
            its wheels itself (``Action.wheels``) runs on ``("continuous",)`` only: the grid
            moves robots by cells.
        needs: the engine settings it needs to sense what it reads (:class:`Need`): the
            Braitenberg avoider reads raw infrared counts, which ``sensors.model = epuck``
            gives.
    """

    name: str
    params_type: type
    build_swarm: Callable[[Any, list[Kind], list[np.random.Generator]], list[Controller]]
    measures: Callable[[Sequence[Any]], dict[str, Any]] | None = None
    states: tuple[str, ...] = ()
    roles: tuple[str, ...] = ()
    waiting: tuple[str, ...] = ()
    recruitment: Recruitment | None = None
    faults: FaultHooks = field(default_factory=FaultHooks)
    message_type: type | None = None
    backend_defaults: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    backends: tuple[str, ...] | None = None
    needs: tuple[Need, ...] = ()

    def __post_init__(self):
        from .backends import BACKENDS
        from .config import ENGINE_SECTIONS

        for need in self.needs:
            section, _, name = need.setting.partition(".")
            if section not in ENGINE_SECTIONS or not name:
                raise TypeError(
                    f"{self.name}: needs names {need.setting!r}, not <section>.<name> of "
                    f"an engine section ({', '.join(ENGINE_SECTIONS)})"
                )

        for backend in self.backends or ():
            if backend not in BACKENDS:
                raise TypeError(
                    f"{self.name}: backends names {backend!r}, not one of {', '.join(BACKENDS)}"
                )
        names = {f.name for f in dataclasses.fields(self.params_type)}
        for backend, values in self.backend_defaults.items():
            if backend not in BACKENDS:
                raise TypeError(
                    f"{self.name}: backend_defaults names backend {backend!r}, "
                    f"not one of {', '.join(BACKENDS)}"
                )
            unknown = sorted(set(values) - names)
            if unknown:
                raise TypeError(
                    f"{self.name}: backend_defaults[{backend!r}] sets "
                    f"{', '.join(unknown)}, not fields of "
                    f"{self.params_type.__name__}"
                )

    def runs_on(self, backend: str) -> bool:
        """Whether this controller runs on ``backend``."""
        return self.backends is None or backend in self.backends


_REGISTRY: dict[str, ControllerSpec] = {}


def register(spec: ControllerSpec) -> ControllerSpec:
    """Add a controller that is not in the catalogue (a test's, or one loaded from a file)."""
    _REGISTRY[spec.name] = spec
    return spec


def unregister(name: str) -> None:
    """Forget a controller added by :func:`register` (a catalogue one is imported again)."""
    _REGISTRY.pop(name, None)


def load_file(path: str | Path) -> ControllerSpec:
    """Import the controller module at ``path`` and register its ``SPEC``.

    For trying an algorithm before it joins ``controllers/`` and the catalogue. The module
    is imported under the name of its file's stem, so its ``SPEC`` must be importable (and
    picklable) by that name in worker processes too: run such trials in this process.
    """
    path = Path(path)
    spec = importlib.util.spec_from_file_location(path.stem, path)
    if spec is None or spec.loader is None:
        raise ConfigError("controller file", str(path), "a Python file")
    module = importlib.util.module_from_spec(spec)
    sys.modules[path.stem] = module
    spec.loader.exec_module(module)
    return register(_spec_of(module, path.stem))


def _spec_of(module: Any, where: str) -> ControllerSpec:
    spec = getattr(module, "SPEC", None)
    if not isinstance(spec, ControllerSpec):
        raise TypeError(f"{where} defines no SPEC = ControllerSpec(...)")
    return spec


def _load(name: str) -> ControllerSpec | None:
    """The spec of ``name``, importing its catalogue module the first time."""
    spec = _REGISTRY.get(name)
    if spec is None and name in catalogue.CONTROLLERS:
        spec = _spec_of(importlib.import_module(catalogue.CONTROLLERS[name]), name)
        if spec.name != name:
            raise TypeError(
                f"{catalogue.CONTROLLERS[name]}.SPEC is named {spec.name!r}, listed as {name!r}"
            )
        _REGISTRY[name] = spec
    return spec


def names() -> list[str]:
    """All controller names (the catalogue's and any registered), sorted; imports none."""
    return sorted(set(catalogue.CONTROLLERS) | set(_REGISTRY))


def get(name: str, field: str = "--algorithm") -> ControllerSpec:
    """The controller registered as ``name``; a ConfigError naming ``field`` otherwise."""
    spec = _load(name) if isinstance(name, str) else None
    if spec is None:
        raise ConfigError(field, name, ", ".join(names()))
    return spec


def specs() -> list[ControllerSpec]:
    """Every controller's spec, by name (imports every catalogue module)."""
    return [get(n) for n in names()]


def initial_item_types(n_robots: int, tau0: float, rng: np.random.Generator) -> list[Kind]:
    """Item types for tau(0): exactly round(tau0 * n) robots, chosen at random, forage P."""
    n_p = int(round(tau0 * n_robots))
    types = [Kind.P] * n_p + [Kind.NP] * (n_robots - n_p)
    order = rng.permutation(n_robots)
    return [types[i] for i in order]
