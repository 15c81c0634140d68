"""The plan a trial runs: a RunSpec resolved once, world file included, and what results record.

A :class:`~epuck_swarm.runspec.RunSpec` is what was asked (flags, a scenario, a design's
configuration). :func:`resolve` turns it, with a seed, into a :class:`Plan`: the world (the
file, or the one generated from the seed), the factors that world really has, the engine, the
controller and its parameters, the faults and the swarm size. ``Trial.build`` takes the plan,
and a result records the plan (:meth:`Plan.record`), so what a run used is what it records:
a world file's Lambda, p, r and distribution come from its header, never from the RunSpec's
defaults.

A value the user gave that contradicts a world file is an error naming both values
(:func:`world_keywords` for what a front end knows was given; :func:`resolve` for a RunSpec
whose value is neither its default nor the world's).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from . import registry
from .config import ENGINE_SECTIONS, Engine, engine_with, replace_fields
from .contract import Kind
from .errors import ConfigError
from .faults import SECTION as FAULTS_SECTION
from .faults import Faults
from .runspec import RunSpec
from .world import World, load_world, read_header

#: The RunSpec fields that describe the world: a world file sets them all.
WORLD_FACTORS = ("distribution", "size", "density", "ratio")
#: The distribution recorded for a world whose file names no generator.
UNNAMED = "custom"
#: How the factors are written in errors (the symbols of algorithms.md §6).
SYMBOLS = {"distribution": "distribution", "size": "Lambda", "density": "p", "ratio": "r"}


@dataclass(frozen=True)
class WorldFactors:
    """The factors a world has, as its file's header records them.

    Attributes:
        distribution: the generator that made it (``custom`` when the header names none).
        size: Lambda, the arena side (cells).
        density: p, the fraction of cells the generator was asked to fill (counted from
            the items when the header does not say).
        ratio: r, the fraction of items that are P (counted likewise; NaN without items).
    """

    distribution: str
    size: int
    density: float
    ratio: float

    def as_dict(self) -> dict[str, Any]:
        """The factors by RunSpec field name."""
        return dataclasses.asdict(self)


def factors_of(world: World) -> WorldFactors:
    """A world's factors: its generator's record (``World.meta``), else counted from it."""
    meta = world.meta
    n_p, n_np = world.count(Kind.P), world.count(Kind.NP)
    counted_ratio = n_p / (n_p + n_np) if n_p + n_np else math.nan
    return WorldFactors(
        distribution=str(meta.get("distribution", UNNAMED)),
        size=world.size,
        density=float(meta.get("density", (n_p + n_np) / world.size**2)),
        ratio=float(meta.get("ratio", counted_ratio)),
    )


def world_file_factors(path: str | os.PathLike, field: str = "world file") -> WorldFactors:
    """The factors of a world file, read from its header alone when it records them."""
    p = Path(path)
    if not p.is_file():
        read_header(p, field)  # the one-line error for a missing file
    return _file_factors(str(p), p.stat().st_mtime_ns, field)


@functools.lru_cache(maxsize=256)
def _file_factors(path: str, mtime_ns: int, field: str) -> WorldFactors:
    header = read_header(path, field)
    meta = header.get("meta")
    if isinstance(meta, dict) and {"distribution", "density", "ratio"} <= set(meta):
        try:
            return WorldFactors(
                str(meta["distribution"]),
                int(header["size"]),
                float(meta["density"]),
                float(meta["ratio"]),
            )
        except (KeyError, TypeError, ValueError):
            pass  # load_world names what is wrong with the file
    return factors_of(load_world(path, field))


def _same(given: Any, actual: Any) -> bool:
    if isinstance(actual, str) or isinstance(given, str):
        return given == actual
    try:
        return math.isclose(float(given), float(actual), rel_tol=1e-12, abs_tol=1e-12)
    except (TypeError, ValueError):
        return False


def _flag(key: str) -> str:
    return "--" + key.replace("_", "-")


def contradiction(
    key: str, given: Any, path: str, factors: WorldFactors, field: str
) -> ConfigError:
    """The error for ``given`` (named ``field``) against the world file's own ``key``."""
    actual = getattr(factors, key)
    return ConfigError(
        field,
        given,
        f"{actual!r}, the {SYMBOLS[key]} of the world file {path} (a world file sets "
        f"Lambda, p, r and the distribution: leave {field} out)",
    )


def check_against_world(
    given: Mapping[str, Any], path: str, name: Callable[[str], str] = _flag
) -> WorldFactors:
    """The world file's factors; a ConfigError for a ``given`` value that contradicts one.

    Args:
        given: values the user set (only those: a default is not a contradiction).
        path: the world file.
        name: how the user wrote a key (``--size``, ``demo.toml: size``), for the error.
    """
    factors = world_file_factors(path)
    for key in WORLD_FACTORS:
        if given.get(key) is not None and not _same(given[key], getattr(factors, key)):
            raise contradiction(key, given[key], path, factors, name(key))
    return factors


def world_keywords(kw: Mapping[str, Any], name: Callable[[str], str] = _flag) -> dict[str, Any]:
    """RunSpec keywords with a world file's factors in place of the given or default ones.

    ``kw`` holds only what the user set (flags, a scenario's keys, a study's); with a
    ``world``, each world factor it sets must be the world's (else a ConfigError naming
    both), and every world factor becomes the world's, so the RunSpec says what will run.
    """
    out = dict(kw)
    if out.get("world") is None:
        return out
    factors = check_against_world(out, str(out["world"]), name)
    for key, value in factors.as_dict().items():
        if key != "ratio" or not math.isnan(value):
            out[key] = value
    return out


@dataclass(frozen=True, eq=False)
class Plan:
    """What one trial runs, resolved once from a RunSpec and a seed.

    Attributes:
        spec: what was asked (the checkpoint and the design's identity keep it).
        seed: the run's seed; every random stream derives from it.
        world: the arena the trial runs in (the file's, or generated from the seed).
        factors: the world's distribution, Lambda, p and r as run (:func:`factors_of`).
        engine: the bodies, senses and physics, with the run's overrides.
        controller: the registered controller (its ``name`` is the ``algorithm``).
        controller_params: its parameter dataclass: defaults, its backend's defaults, the
            run's values.
        faults: the faults injected (none by default).
        n_robots: the swarm size, round(c x Lambda) of the world run, or a benchmark's own.
        notes: what resolution decided that the user should hear (one line each).
        origin: which code the controller is (built-in, plugin or file, with the file and
            its SHA-256), as this process loaded it; None: asked of the registry.
    """

    spec: RunSpec
    seed: int
    world: World
    factors: WorldFactors
    engine: Engine
    controller: registry.ControllerSpec
    controller_params: Any
    faults: Faults
    n_robots: int
    notes: tuple[str, ...] = ()
    origin: registry.Origin | None = None

    @property
    def algorithm(self) -> str:
        """The controller's name."""
        return self.controller.name

    @property
    def backend(self) -> str:
        """The backend: continuous or grid."""
        return self.spec.backend

    @property
    def swarm_density(self) -> float:
        """The swarm density c (robots per arena side)."""
        return self.spec.swarm_density

    @property
    def steps(self) -> int:
        """The trial's length (source steps)."""
        return self.spec.steps

    @property
    def record_every(self) -> int:
        """The time series' period (steps)."""
        return self.spec.record_every

    @property
    def tau(self) -> float:
        """The fraction of robots starting on P items (tau at step 0)."""
        return self.spec.tau

    def record(self) -> dict[str, Any]:
        """Every setting of the run as it ran: what ``--json`` and result rows call config.

        The RunSpec's fields with the world's factors in place of the asked ones, each
        engine section, the faults, the controller's parameters (under its name) and its
        origin (``controller_origin``: kind, source, file, SHA-256), the controller
        defaults its backend changed, and the world's own record
        (``world_meta``, ``cell_size``).
        """
        spec = self.spec
        out: dict[str, Any] = {"algorithm": self.algorithm, "backend": self.backend}
        out.update(self.factors.as_dict())
        out.update(
            tau=spec.tau,
            swarm_density=spec.swarm_density,
            steps=spec.steps,
            record_every=spec.record_every,
            world=spec.world,
            controller=spec.controller,
            controller_sha256=spec.controller_sha256,
        )
        for section in ENGINE_SECTIONS:
            out[section] = dataclasses.asdict(getattr(self.engine, section))
        out[FAULTS_SECTION] = dataclasses.asdict(self.faults)
        out[self.algorithm] = dataclasses.asdict(self.controller_params)
        if self.controller.provenance is not None:
            out[self.algorithm].update(self.controller.provenance(self.controller_params))
        out["controller_origin"] = (self.origin or registry.origin(self.algorithm)).as_dict()
        out["backend_defaults"] = {
            f"{self.algorithm}.{k}": v for k, v in spec.backend_defaults().items()
        }
        out["world_meta"] = dict(self.world.meta)
        out["cell_size"] = self.world.cell_size
        return out


def resolve(
    spec: RunSpec, seed: int, world: World | None = None, n_robots: int | None = None
) -> Plan:
    """The plan of ``spec`` run with ``seed``: everything a trial needs, decided once.

    Args:
        spec: the run.
        seed: its seed (a generated world is drawn from it).
        world: a world to run instead of the spec's (a benchmark's, a test's scene); its
            factors are what is recorded.
        n_robots: a swarm size instead of round(c x Lambda) (benchmarks beyond c = 1).

    Raises:
        ConfigError: a world file that cannot be read, a world factor of ``spec`` that is
            neither its default nor the world file's, or a swarm the start cells cannot hold.
    """
    if world is None:
        world = _world(spec, seed)
    factors = factors_of(world)
    controller = registry.get(spec.algorithm)
    controller_params = _controller_params(spec, controller)
    params, notes = meet_needs(spec, controller, controller_params)
    return Plan(
        spec=spec,
        seed=seed,
        world=world,
        factors=factors,
        engine=engine_with(params),
        controller=controller,
        controller_params=controller_params,
        faults=replace_fields(Faults(), FAULTS_SECTION, params.get(FAULTS_SECTION, {})),
        n_robots=swarm_size(spec, world) if n_robots is None else n_robots,
        notes=notes,
        origin=registry.origin(spec.algorithm),
    )


def _controller_params(spec: RunSpec, controller: registry.ControllerSpec) -> Any:
    """The controller's parameters: its defaults, its backend's, then the run's."""
    values = {**spec.backend_defaults(), **spec.params.get(spec.algorithm, {})}
    return replace_fields(controller.params_type(), spec.algorithm, values)


def meet_needs(
    spec: RunSpec,
    controller: registry.ControllerSpec | None = None,
    controller_params: Any = None,
) -> tuple[dict[str, dict[str, Any]], tuple[str, ...]]:
    """The run's parameters with what its controller needs (``ControllerSpec.needs``).

    Laid over the engine settings its controller imposes (``ControllerSpec.engine``, through
    :meth:`RunSpec.engine_params`), which a run may not set otherwise.

    Returns:
        The parameters to run with and a note for each setting switched on the way.

    Raises:
        ConfigError: naming the setting, for a run that sets another value than the one
            its controller needs (and whose parameters do not make it do without).
    """
    controller = controller or registry.get(spec.algorithm)
    if controller_params is None:
        controller_params = _controller_params(spec, controller)
    params = {k: dict(v) for k, v in spec.engine_params().items()}
    notes = []
    for need in controller.needs:
        section, _, name = need.setting.partition(".")
        given = params.get(section, {}).get(name)
        if given == need.value or (need.met_by is not None and need.met_by(controller_params)):
            continue
        if given is not None or not need.switch:
            raise ConfigError(
                need.setting,
                given if given is not None else getattr(getattr(Engine(), section), name),
                f"{need.value!r}: {controller.name} reads {need.what} (add {need.flag})",
            )
        params.setdefault(section, {})[name] = need.value
        notes.append(
            f"{controller.name} reads {need.what}: running with {need.setting} = {need.value}"
        )
    return params, tuple(notes)


def _world(spec: RunSpec, seed: int) -> World:
    """The spec's world: its file (checked against the spec's world factors) or generated."""
    if spec.world is None:
        from epuck_swarm.worlds import generate

        return generate(spec.distribution, spec.size, spec.density, spec.ratio, seed)
    world = load_world(spec.world)
    factors = factors_of(world)
    for key in WORLD_FACTORS:
        given, default = getattr(spec, key), getattr(RunSpec, key)
        if not _same(given, default) and not _same(given, getattr(factors, key)):
            raise contradiction(key, given, spec.world, factors, _flag(key))
    return world


def swarm_size(spec: RunSpec, world: World) -> int:
    """round(c x Lambda) robots for the world run, at least one, at most its start cells."""
    n = max(1, int(round(spec.swarm_density * world.size)))
    if n > len(world.start_cells):
        raise ConfigError(
            "--swarm-density",
            spec.swarm_density,
            f"at most {len(world.start_cells) / world.size:.3f} for this world "
            f"({len(world.start_cells)} start cells)",
        )
    return n
