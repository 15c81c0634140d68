"""Controllers registered by name, what each declares to the engine, and how a swarm is built.

The engine (trial loop, recorder, fault injector, backends) names no algorithm: whatever an
algorithm adds to the measurements, to fault injection or to communication, its
:class:`ControllerSpec` declares, as Mesa's models hand their reporters to the collector.
This module is the one place that finds controllers: the built-in ones (listed in
:mod:`epuck_swarm.catalogue`), those installed packages declare under the entry-point group
``epuck_swarm.controllers``, a Python file (``--controller FILE.py``) and ``module:attr``.
Every command and every worker process asks it by name (:func:`get`) or by reference
(:func:`resolve`); each controller's :class:`Origin` (kind, file, SHA-256) is what results
record. A built-in or a plugin is imported the first time its name is asked for, so this
module imports no controller and a controller module can import it.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import importlib.metadata
import sys
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import catalogue, loading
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
        program: ``(params, item_types, rngs) -> SwarmProgram``, the swarm path's twin of
            ``build_swarm`` (:mod:`epuck_swarm.swarm`): the whole swarm decided in compiled
            code over state columns, giving the trace the per-robot controllers give. None:
            the trial takes the per-robot path (``Controller.act``).
        senses: the senses beyond the Perception's own fields that its robots read
            (``Perception.senses``, measured on demand: :data:`~epuck_swarm.backends.
            senses.SENSES`); continuous backend only.
        decides: how often its robots decide: ``step`` (once a source step) or ``tick``
            (every physics tick: the trial senses and asks them every tick, and the
            step's observers see the step's actions merged, :func:`~epuck_swarm.trial.
            merge_actions`); ``tick`` is for the continuous backend only.
        engine: ``(params) -> {section: {field: value}}``, the engine settings its runs
            need, given its parameters (a Webots controller's tick is its basic time
            step); a run's own ``--param`` of those fields is refused. None: none. (For a
            setting with a safe default that a run may leave unset, see ``needs``.)
        observers: ``(controllers) -> [Observer]``, observers its runs carry (the Webots
            scripts' end of run); None: none.
        checkpoints: whether a run's controllers can be written to a checkpoint (a
            running Python script cannot).
        provenance: ``(params) -> {name: value}``, what a result records, beside its
            parameters, of code the controller runs that is not its own (a Webots script's
            SHA-256); None: nothing.
        backends_for: ``(params) -> backends or None``, for a controller whose backends
            depend on its parameters (the evolved forager: on what its weights file's
            network outputs); None: ``backends`` alone decides.
        needs: the engine settings it needs to sense what it reads (:class:`Need`): a
            run that leaves one unset gets it, with a note; one that sets another value is
            refused naming the flag to add. The Braitenberg avoider reads raw infrared
            counts, which ``sensors.model = epuck`` gives.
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
    program: Callable[[Any, list[Kind], list[np.random.Generator]], Any] | None = None
    senses: tuple[str, ...] = ()
    decides: str = "step"
    engine: Callable[[Any], dict[str, dict[str, Any]]] | None = None
    observers: Callable[[Sequence[Any]], Sequence[Any]] | None = None
    checkpoints: bool = True
    provenance: Callable[[Any], dict[str, Any]] | None = None
    backends_for: Callable[[Any], tuple[str, ...] | None] | None = None
    needs: tuple[Need, ...] = ()

    def __post_init__(self):
        from .backends import BACKENDS
        from .backends.senses import SENSES
        from .config import ENGINE_SECTIONS

        for need in self.needs:
            section, _, name = need.setting.partition(".")
            if section not in ENGINE_SECTIONS or not name:
                raise TypeError(
                    f"{self.name}: needs names {need.setting!r}, not <section>.<name> of "
                    f"an engine section ({', '.join(ENGINE_SECTIONS)})"
                )

        if self.decides not in ("step", "tick"):
            raise TypeError(f"{self.name}: decides is {self.decides!r}, not step or tick")
        if (self.decides == "tick" or self.senses) and self.backends != ("continuous",):
            raise TypeError(
                f"{self.name}: a controller that decides every tick or reads senses runs on "
                "the continuous backend only: declare backends=('continuous',)"
            )
        unknown = sorted(set(self.senses) - set(SENSES))
        if unknown:
            raise TypeError(
                f"{self.name}: senses names {', '.join(unknown)}, not of {', '.join(SENSES)}"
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

    def runs_on(self, backend: str, params: Any = None) -> bool:
        """Whether this controller runs on ``backend`` (with ``params``, if given)."""
        backends = self.backends_of(params)
        return backends is None or backend in backends

    def backends_of(self, params: Any = None) -> tuple[str, ...] | None:
        """The backends it runs on with ``params`` (its defaults when None); None: every one."""
        if self.backends_for is None:
            return self.backends
        return self.backends_for(self.params_type() if params is None else params)


#: Where a controller's code comes from (:attr:`Origin.kind`).
BUILT_IN, PLUGIN, FILE, MODULE, REGISTERED = "built-in", "plugin", "file", "module", "registered"
ORIGINS = (BUILT_IN, PLUGIN, FILE, MODULE, REGISTERED)


@dataclass(frozen=True)
class Origin:
    """Which code a controller is, as every result of it records.

    Attributes:
        kind: ``built-in`` (listed in :mod:`epuck_swarm.catalogue`), ``plugin`` (an entry
            point of an installed package, group ``epuck_swarm.controllers``), ``file``
            (``--controller FILE.py``), ``module`` (``--controller module:attr``) or
            ``registered`` (:func:`register` called by code in this process only).
        source: what finds it again: the module (built-in), the entry point's
            ``module:attr`` (plugin), the file's absolute path (file), ``module:attr``
            (module).
        file: the Python file that defines its ``SPEC``, or None if it has none.
        sha256: the SHA-256 of that file (hex), or None.
        package: a plugin's distribution, ``name version``; None otherwise.
    """

    kind: str
    source: str
    file: str | None = None
    sha256: str | None = None
    package: str | None = None

    def as_dict(self) -> dict[str, Any]:
        """The origin as plain data (a result's ``controller_origin``)."""
        return dataclasses.asdict(self)

    def describe(self) -> str:
        """One phrase for messages: ``the plugin levy_forager:SPEC (epuck-swarm-levy 0.1.0)``."""
        where = {
            BUILT_IN: "the built-in controller",
            PLUGIN: f"the plugin {self.source} ({self.package})",
            FILE: f"the file {self.source}",
            MODULE: f"the module {self.source}",
            REGISTERED: f"the controller registered by {self.source}",
        }
        return where[self.kind]


class NameClash(ConfigError):
    """Two controllers declare one name: which one a run would get is not for us to guess."""

    def __init__(self, name: str, first: Origin, second: Origin):
        super().__init__("controller name", name, "a name declared once")
        self.args = (
            f"controller name {name!r} is declared twice, by {first.describe()} and by "
            f"{second.describe()}; rename one of them (a plugin's controller is named by "
            "its entry point, a file's by its ControllerSpec)",
        )


class LoadError(ConfigError):
    """A controller's code cannot be loaded: one line names it and says why."""

    def __init__(self, field: str, value: str, why: str):
        super().__init__(field, value, why)
        self.args = (f"{field}: {value}: {why}",)


_REGISTRY: dict[str, ControllerSpec] = {}
_ORIGINS: dict[str, Origin] = {}
#: Loaded controller files by absolute path: (SHA-256, the controller's name).
_FILES: dict[str, tuple[str, str]] = {}


@functools.cache
def _plugins() -> dict[str, list[importlib.metadata.EntryPoint]]:
    """The installed plugins' entry points by name (a name may be declared twice)."""
    out: dict[str, list[importlib.metadata.EntryPoint]] = {}
    for ep in sorted(loading.entry_points(), key=lambda e: (e.name, loading.package_of(e))):
        out.setdefault(ep.name, []).append(ep)
    return out


def _plugin_origin(ep: importlib.metadata.EntryPoint) -> Origin:
    return Origin(PLUGIN, ep.value, package=loading.package_of(ep))


def _declared(name: str) -> list[Origin]:
    """Every origin that declares ``name`` without importing anything (built-in, plugins)."""
    out = [Origin(BUILT_IN, catalogue.CONTROLLERS[name])] if name in catalogue.CONTROLLERS else []
    return out + [_plugin_origin(ep) for ep in _plugins().get(name, [])]


def register(spec: ControllerSpec, origin: Origin | None = None) -> ControllerSpec:
    """Add a controller under its name (a test's, or one loaded from a file or module).

    Raises:
        NameClash: the name is a built-in's, an installed plugin's, or another loaded
            controller's.
    """
    origin = origin or Origin(REGISTERED, getattr(spec.build_swarm, "__module__", "?"))
    declared = _declared(spec.name)
    if declared:
        raise NameClash(spec.name, declared[0], origin)
    known = _ORIGINS.get(spec.name)
    if known is not None and _REGISTRY.get(spec.name) is not spec:
        if not (known.kind == origin.kind == FILE and known.source == origin.source):
            raise NameClash(spec.name, known, origin)  # a file loaded again is not a clash
    _put(spec, origin)
    return spec


def _put(spec: ControllerSpec, origin: Origin) -> None:
    _REGISTRY[spec.name] = spec
    _ORIGINS[spec.name] = origin


def unregister(name: str) -> None:
    """Forget a controller added by :func:`register` or loaded (a built-in is imported again)."""
    _REGISTRY.pop(name, None)
    _ORIGINS.pop(name, None)
    for path, (_, owner) in list(_FILES.items()):
        if owner == name:
            del _FILES[path]


def _spec_of(obj: Any, where: str, field: str) -> ControllerSpec:
    """``obj`` if it is a ControllerSpec, else its module-level ``SPEC``."""
    spec = obj if isinstance(obj, ControllerSpec) else getattr(obj, "SPEC", None)
    if not isinstance(spec, ControllerSpec):
        raise LoadError(field, where, "defines no SPEC = ControllerSpec(...)")
    return spec


def load_file(
    path: str | Path, sha256: str | None = None, field: str = "--controller"
) -> ControllerSpec:
    """Import the controller file at ``path`` and register its ``SPEC`` by its name.

    Every process that runs the controller loads it itself (a sweep's workers and Dask's
    included) from the path and the SHA-256 its run carries: a file that changed since
    then is refused rather than run. The module is imported under its file's stem (with the
    hash's first digits appended when another module has that name).

    Args:
        path: the Python file.
        sha256: the SHA-256 it must have (a planned run's); None: whatever it holds now
            (loaded again if it changed since this process last loaded it).
        field: how the user named it, for errors.

    Raises:
        LoadError: no such file, a file that raises on import or defines no ``SPEC``, or a
            file whose SHA-256 is not ``sha256``.
        NameClash: its ``SPEC``'s name is a built-in's, a plugin's or another file's.
    """
    p = Path(path).expanduser().resolve()
    key = str(p)
    known = _FILES.get(key)
    if known is not None and sha256 is not None and known[0] == sha256:
        return _REGISTRY[known[1]]  # planned and loaded: the code that runs is that code
    if not p.is_file():
        raise LoadError(field, str(path), "no such Python file")
    digest = loading.sha256_of(p.read_bytes())
    if sha256 is not None and digest != sha256:
        raise LoadError(
            field,
            key,
            f"it changed since the run was planned (SHA-256 {digest[:12]}..., the run's is "
            f"{sha256[:12]}...); restore the file, or plan the runs again",
        )
    if known is not None and known[0] == digest:
        return _REGISTRY[known[1]]
    name = p.stem
    other = sys.modules.get(name)
    if other is not None and getattr(other, "__file__", None) != key:
        name = f"{p.stem}_{digest[:12]}"  # another module has the stem: a name of its own
    try:
        module = loading.import_file(p, name)
    except loading.ImportFailed as e:
        raise LoadError(field, key, str(e)) from None
    try:
        spec = _spec_of(module, key, field)
    except LoadError:
        sys.modules.pop(name, None)
        raise
    if known is not None and known[1] != spec.name:
        unregister(known[1])
    register(spec, Origin(FILE, key, key, digest))
    _FILES[key] = (digest, spec.name)
    return spec


def load_module(ref: str, sha256: str | None = None, field: str = "--controller") -> ControllerSpec:
    """Import ``module:attr`` (a ControllerSpec, or a module defining ``SPEC``) and register it.

    Args:
        ref: ``package.module:SPEC``; the module must be importable in every process that
            runs it (on ``PYTHONPATH`` there).
        sha256: the SHA-256 the module's file must have (a planned run's), or None.
        field: how the user named it, for errors.

    Raises:
        LoadError: the module does not import, has no such attribute, or its file changed.
        NameClash: as for :func:`load_file`.
    """
    known = _ORIGINS.get(_MODULES.get(ref, ""))
    if known is not None and (sha256 is None or known.sha256 == sha256):
        return _REGISTRY[_MODULES[ref]]
    try:
        obj, module = loading.import_attr(ref)
    except loading.ImportFailed as e:
        raise LoadError(field, ref, str(e)) from None
    spec = _spec_of(obj, ref, field)
    file = getattr(module, "__file__", None)
    digest = loading.file_digest(file)
    if sha256 is not None and digest != sha256:
        raise LoadError(
            field,
            ref,
            f"its file {file} changed since the run was planned (SHA-256 "
            f"{str(digest)[:12]}..., the run's is {sha256[:12]}...)",
        )
    register(spec, Origin(MODULE, ref, file, digest))
    _MODULES[ref] = spec.name
    return spec


#: Loaded ``module:attr`` references: the controller's name.
_MODULES: dict[str, str] = {}


def resolve(ref: str, sha256: str | None = None, field: str = "--controller") -> ControllerSpec:
    """The controller a ``--controller`` value names: ``FILE.py``, ``module:attr`` or a name.

    Args:
        ref: a Python file (ends in ``.py``), ``module:attr``, or a registered name.
        sha256: what the file must hash to (see :func:`load_file`); ignored for a name.
        field: how the user named it, for errors.
    """
    if not isinstance(ref, str) or not ref:
        raise ConfigError(field, ref, "a Python file (FILE.py), module:attr or a controller name")
    if loading.is_file_ref(ref):
        return load_file(ref, sha256, field)
    if loading.is_module_ref(ref):
        return load_module(ref, sha256, field)
    return get(ref, field)


def _load(name: str, field: str) -> ControllerSpec | None:
    """The spec of ``name``, importing its built-in module or plugin the first time."""
    spec = _REGISTRY.get(name)
    if len(_plugins().get(name, ())) + (name in catalogue.CONTROLLERS) > 1:
        declared = _declared(name)  # even once loaded: which one a run gets is not ours
        raise NameClash(name, declared[0], declared[1])
    if spec is not None:
        return spec
    declared = _declared(name)
    if not declared:
        return None
    origin = declared[0]
    if origin.kind == BUILT_IN:
        module = importlib.import_module(origin.source)
        spec = _spec_of(module, origin.source, field)
        if spec.name != name:
            raise TypeError(f"{origin.source}.SPEC is named {spec.name!r}, listed as {name!r}")
        file = getattr(module, "__file__", None)
    else:
        (ep,) = _plugins()[name]
        try:
            obj = ep.load()
        except Exception as e:  # noqa: BLE001  (an installed package's error: one line)
            detail = str(e).splitlines()[0] if str(e) else ""
            raise LoadError(
                field, name, f"{origin.describe()} raised {type(e).__name__} on import: {detail}"
            ) from None
        spec = _spec_of(obj, f"{name} = {ep.value}", field)
        if spec.name != name:
            raise LoadError(
                field,
                name,
                f"{origin.describe()} gives a ControllerSpec named {spec.name!r}; a plugin's "
                "entry point and its ControllerSpec name the controller alike",
            )
        file = getattr(sys.modules.get(ep.module), "__file__", None)
    _put(spec, dataclasses.replace(origin, file=file))
    return spec


def names() -> list[str]:
    """Every controller name: built-in, installed plugins', loaded; sorted. Imports none."""
    return sorted(set(catalogue.CONTROLLERS) | set(_plugins()) | set(_REGISTRY))


def get(name: str, field: str = "--algorithm") -> ControllerSpec:
    """The controller named ``name``; a ConfigError naming ``field`` otherwise.

    Raises:
        ConfigError: no controller has that name (the message lists them all).
        NameClash: two controllers declare it.
        LoadError: its plugin does not import.
    """
    spec = _load(name, field) if isinstance(name, str) else None
    if spec is None:
        raise ConfigError(field, name, ", ".join(names()))
    return spec


def origin(name: str) -> Origin:
    """Where the controller ``name`` came from, its file's SHA-256 included.

    The hash of a built-in's or a plugin's file is read the first time it is asked for.
    """
    get(name)
    found = _ORIGINS.get(name) or Origin(
        REGISTERED, getattr(_REGISTRY[name].build_swarm, "__module__", "?")
    )
    if found.sha256 is None and found.file is not None:
        found = dataclasses.replace(found, sha256=loading.file_digest(found.file))
        _ORIGINS[name] = found
    return found


def portable(name: object) -> Origin | None:
    """The origin of ``name`` if a file or a module loaded it here, else None (loads nothing).

    Such a controller is known only to the processes that load it, so a run of it carries
    this origin's source and SHA-256 (``RunSpec.controller``) to every process it goes to.
    """
    found = _ORIGINS.get(name) if isinstance(name, str) else None
    return found if found is not None and found.kind in (FILE, MODULE) else None


def clashes() -> list[NameClash]:
    """The error of each name that two built-in or installed controllers declare."""
    out = []
    for name in sorted(set(catalogue.CONTROLLERS) | set(_plugins())):
        declared = _declared(name)
        if len(declared) > 1:
            out.append(NameClash(name, declared[0], declared[1]))
    return out


@contextmanager
def registered(spec: ControllerSpec) -> Iterator[ControllerSpec]:
    """``spec`` known by its name while the block runs, whatever had that name before.

    For checking a spec that is not registered (:func:`epuck_swarm.checks.check_controller`),
    a built-in's variant included; what had the name is back afterwards.
    """
    name = spec.name
    before = (_REGISTRY.get(name), _ORIGINS.get(name))
    if before[0] is spec:
        yield spec
        return
    _put(spec, Origin(REGISTERED, getattr(spec.build_swarm, "__module__", "?")))
    try:
        yield spec
    finally:
        _REGISTRY.pop(name, None)
        _ORIGINS.pop(name, None)
        if before[0] is not None:
            _REGISTRY[name] = before[0]
        if before[1] is not None:
            _ORIGINS[name] = before[1]


def refresh() -> None:
    """Read the installed plugins again (a package installed while this process runs)."""
    loading.entry_points.cache_clear()
    _plugins.cache_clear()


def specs() -> list[ControllerSpec]:
    """Every controller's spec, by name (imports every built-in and plugin)."""
    return [get(n) for n in names()]


def initial_item_types(n_robots: int, tau0: float, rng: np.random.Generator) -> list[Kind]:
    """Item types for tau(0): exactly round(tau0 * n) robots, chosen at random, forage P."""
    n_p = int(round(tau0 * n_robots))
    types = [Kind.P] * n_p + [Kind.NP] * (n_robots - n_p)
    order = rng.permutation(n_robots)
    return [types[i] for i in order]
