"""What one trial is: the resolved configuration behind every ``run`` flag and file key."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Annotated, Any

from . import registry
from .backends import BACKENDS
from .config import (
    ENGINE_SECTIONS,
    SHARED_SECTIONS,
    Engine,
    engine_with,
    replace_fields,
    split_params,
)
from .errors import ConfigError
from .faults import SECTION as FAULTS_SECTION
from .faults import Faults
from .validation import above, as_flag, at_least, between, check, one_of, parse_field

#: The sensor choices the grid can model: the source's idealised senses.
GRID_SENSORS = {"model": "source", "ring": "regular", "response": "linear"}


def beyond_grid(sensors: Any) -> tuple[str, str] | None:
    """The first sensor choice the grid cannot model, as (field, value), or None."""
    for name, idealised in GRID_SENSORS.items():
        if getattr(sensors, name) != idealised:
            return name, getattr(sensors, name)
    return None


def known_sections() -> list[str]:
    """Every ``params`` section: the shared ones and each controller's, sorted."""
    return sorted(set(SHARED_SECTIONS) | set(registry.names()))


def section_type(section: str) -> type:
    """The parameter dataclass of a ``params`` section.

    Raises:
        ConfigError: naming ``--param``, for a section that is none of :func:`known_sections`.
    """
    if section in ENGINE_SECTIONS:
        return type(getattr(Engine(), section))
    if section == FAULTS_SECTION:
        return Faults
    if section in registry.names():
        return registry.get(section).params_type
    raise ConfigError("--param", section, "a section among " + ", ".join(known_sections()))


def check_table(section: str, values: dict[str, Any], where: str) -> None:
    """Check a file's ``[params.<section>]`` table, naming it as the TOML table it is.

    Args:
        section: the table's section.
        values: its keys and typed values.
        where: the file, as errors name it (``demo.toml``).

    Raises:
        ConfigError: naming ``<where>: [params.<section>]`` (and the key, for a bad key or
            value), for a section or a field that does not exist or a value out of range.
    """
    table = f"{where}: [params.{section}]"
    known = known_sections()
    if section not in known:
        raise ConfigError(
            table, section, "a table among " + ", ".join(f"[params.{k}]" for k in known)
        )
    try:
        if section in ENGINE_SECTIONS:
            engine_with({section: values})
        else:
            replace_fields(section_type(section)(), section, values)
    except ConfigError as e:
        name = e.field.removeprefix(f"{section}.")
        raise ConfigError(
            f"{table} {name}" if name != e.field else table, e.value, e.allowed
        ) from None


def unused_sections(algorithms: Any, sections: Any) -> list[str]:
    """The controller sections among ``sections`` that no algorithm of ``algorithms`` reads.

    A run ignores another algorithm's parameters (they are checked, not used); a user who
    set them most likely meant that algorithm to run, so the front ends warn.
    """
    running = set(algorithms)
    return [s for s in sections if s not in SHARED_SECTIONS and s not in running]


def params_from_text(pairs: list[str], field: str = "--param") -> dict[str, dict[str, Any]]:
    """``section.name=value`` flags as typed ``params``, each value read as its field's kind.

    The one place text becomes a parameter value; everything else (scenario files, designs,
    tuning spaces) gives typed values, and a string where a number belongs is refused.
    """
    return {
        section: {
            name: parse_field(section_type(section), section, name, text)
            for name, text in values.items()
        }
        for section, values in split_params(pairs, field).items()
    }


#: The algorithm of a run that names none.
DEFAULT_ALGORITHM = "naive"


@dataclass(frozen=True)
class RunSpec:
    """One trial configuration (the ``run`` flags; the design factors of a sweep).

    Attributes:
        algorithm: controller name: a built-in, an installed plugin's, or the one
            ``controller`` loads (``epuck-swarm controllers`` lists them).
        backend: continuous or grid.
        distribution: the item distribution epsilon of a generated world.
        size: Lambda, the arena side (cells).
        density: p, the fraction of cells holding an item, in (0, 1].
        ratio: r, the fraction of items that are P, in [0, 1].
        tau: tau(0), the fraction of robots starting with item type P, in [0, 1].
        swarm_density: c; the swarm has round(c * Lambda) robots; in (0, 1].
        steps: trial length (source steps); 10,000 in the source.
        record_every: time-series period (steps); 200 in the source.
        world: a world file to use instead of generating one (then distribution, size,
            density and ratio come from its header: :func:`epuck_swarm.plan.resolve`).
        controller: where a controller that is neither built in nor installed comes from:
            a Python file (its absolute path once resolved) or ``module:attr``; the
            registry loads it in whichever process builds this spec (a sweep's workers
            too), and ``algorithm`` is then its name. None for a built-in or a plugin.
        controller_sha256: the SHA-256 of that controller's file, read when the spec was
            first built; a process that finds the file changed refuses the run.
        params: overrides by section: engine sections (body, sensors, navigation, physics, grid),
            ``faults`` (:class:`~epuck_swarm.faults.Faults`) or a controller name, e.g.
            ``{"honey_bee": {"t_wait": 300}}``; typed values (``--param`` text is read by
            :func:`params_from_text`).
    """

    algorithm: Annotated[str, one_of(full=registry.names)] = DEFAULT_ALGORITHM
    backend: Annotated[str, one_of(*BACKENDS)] = "continuous"
    distribution: str = "uniform"
    size: Annotated[int, at_least(8)] = 50
    density: Annotated[float, above(0, high=1)] = 0.2
    ratio: Annotated[float, between(0, 1)] = 0.5
    tau: Annotated[float, between(0, 1)] = 0.5
    swarm_density: Annotated[float, above(0, high=1)] = 0.5
    steps: Annotated[int, at_least(1)] = 10_000
    record_every: Annotated[int, at_least(1)] = 200
    world: str | None = None
    controller: str | None = None
    controller_sha256: str | None = None
    params: dict[str, dict[str, Any]] = field(default_factory=dict)

    def __post_init__(self):
        self._find_controller()
        check(self, "run", label=as_flag)
        spec = registry.get(self.algorithm)
        params = self.controller_params() if spec.backends_for is not None else None
        if not spec.runs_on(self.backend, params):
            raise ConfigError(
                "--backend",
                self.backend,
                f"{', '.join(spec.backends_of(params) or ())} ({self.algorithm} runs there only)",
            )
        known = known_sections()
        for section in self.params:
            if section not in known:
                raise ConfigError("--param", section, "a section among " + ", ".join(known))
        sensors = self.engine().sensors  # every engine section checked here
        beyond = beyond_grid(sensors) if self.backend == "grid" else None
        if beyond is not None:
            name, value = beyond
            raise ConfigError(
                f"sensors.{name}",
                value,
                f"{GRID_SENSORS[name]} on the grid backend (its sensors are lattice "
                "directions); use --backend continuous",
            )
        self.controller_params()
        for section, values in self.params.items():  # another algorithm's: checked, unused
            if section not in SHARED_SECTIONS and section != self.algorithm:
                replace_fields(registry.get(section).params_type(), section, values)
        faults = self.faults()
        if faults.destroy_fraction > 0 and faults.destroy_step >= self.steps:
            raise ConfigError(
                f"{FAULTS_SECTION}.destroy_step",
                faults.destroy_step,
                f"an integer below --steps ({self.steps}) when "
                f"{FAULTS_SECTION}.destroy_fraction > 0",
            )

    def _find_controller(self) -> None:
        """Load ``controller`` (checking its SHA-256), or fill it in from the algorithm's origin.

        A file's or a module's controller always travels with its source and hash, so that a
        worker process given this spec loads the very code it was planned with.
        """
        if self.controller is None:
            if self.controller_sha256 is not None:
                raise ConfigError(
                    "controller_sha256", self.controller_sha256, "nothing without a controller"
                )
            origin = registry.portable(self.algorithm)
            if origin is None:
                return
        else:
            spec = registry.resolve(self.controller, self.controller_sha256)
            if self.algorithm not in (spec.name, DEFAULT_ALGORITHM):
                raise ConfigError(
                    "--algorithm",
                    self.algorithm,
                    f"{spec.name}, the controller of --controller {self.controller} (or nothing)",
                )
            object.__setattr__(self, "algorithm", spec.name)
            origin = registry.portable(spec.name)
        object.__setattr__(self, "controller", origin.source if origin else None)
        object.__setattr__(self, "controller_sha256", origin.sha256 if origin else None)

    def faults(self) -> Faults:
        """The faults to inject in this run (none by default)."""
        return replace_fields(Faults(), FAULTS_SECTION, self.params.get(FAULTS_SECTION, {}))

    def engine(self) -> Engine:
        """The engine configuration with this run's overrides and its controller's needs."""
        return engine_with(self.engine_params())

    def engine_params(self) -> dict[str, dict[str, Any]]:
        """This run's ``params`` with the engine settings its controller needs laid over.

        A controller may need engine settings (``ControllerSpec.engine``: a Webots
        controller's tick is its basic time step); a run that sets one of them otherwise
        is refused, naming the field.
        """
        spec = registry.get(self.algorithm)
        if spec.engine is None:
            return self.params
        merged = {section: dict(values) for section, values in self.params.items()}
        for section, values in spec.engine(self.controller_params()).items():
            own = merged.setdefault(section, {})
            for name, value in values.items():
                if name in own and own[name] != value:
                    raise ConfigError(
                        f"{section}.{name}",
                        own[name],
                        f"{value!r}, which --algorithm {self.algorithm} runs with",
                    )
                own[name] = value
        return merged

    def controller_params(self) -> Any:
        """The controller's parameter dataclass: its backend's defaults, then this run's."""
        spec = registry.get(self.algorithm)
        values = {**self.backend_defaults(), **self.params.get(self.algorithm, {})}
        return replace_fields(spec.params_type(), self.algorithm, values)

    def backend_defaults(self) -> dict[str, Any]:
        """The controller defaults this run's backend changes and the run does not set."""
        own = registry.get(self.algorithm).backend_defaults.get(self.backend, {})
        mine = self.params.get(self.algorithm, {})
        return {k: v for k, v in own.items() if k not in mine}

    def resolved(self) -> dict[str, Any]:
        """Every setting asked for, defaults included (a crash report's context).

        What a run used and records is its plan's (:meth:`epuck_swarm.plan.Plan.record`):
        with a world file, the world's factors replace these.
        """
        out = {
            f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "params"
        }
        engine = self.engine()
        for section in ENGINE_SECTIONS:
            out[section] = dataclasses.asdict(getattr(engine, section))
        out[FAULTS_SECTION] = dataclasses.asdict(self.faults())
        out[self.algorithm] = dataclasses.asdict(self.controller_params())
        out["backend_defaults"] = {
            f"{self.algorithm}.{k}": v for k, v in self.backend_defaults().items()
        }
        return out

    def replace(self, **changes: Any) -> RunSpec:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)
