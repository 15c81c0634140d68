"""Experiment designs (TOML): factors crossed into configurations, each run ``runs`` times.

A design file holds ``runs`` (per configuration), ``steps``, an optional base ``seed`` (0),
``record_every`` and ``description``, and a ``[factors]`` table whose keys are the ``run``
flags in snake case (``algorithm``, ``backend``, ``size``, ``density``, ``ratio``,
``distribution``, ``tau``, ``swarm_density``, ``world``) or ``"param.<section>.<name>"`` for
an engine, fault (``faults``) or controller parameter, each a non-empty list. A factor left
out takes the RunSpec default.

Seeds and run ids are a hash of the base seed, the canonical configuration and the run index,
so a run means the same trial whatever the worker count, the execution order or the other
configurations of the design: adding a factor value never changes an existing run.

``same_seeds`` (a list of factor keys, optional) pairs the levels of those factors: a run's
seed then hashes the configuration without them, so run i of ``backend = "grid"`` and run i
of ``backend = "continuous"`` are the same world, swarm and random streams on two bodies
(``epuck-swarm compare DESIGN``). Run ids still name every run apart.

``sample = N`` (optional) runs N configurations of the full factorial, drawn uniformly
without replacement from a permutation seeded by the base seed alone: the same N and seed give
the same configurations, a larger N keeps a smaller one's, and a sampled configuration's runs
are the same runs (ids and seeds) as in the whole design.

``controller`` (optional) loads controllers that are neither built in nor installed: a
Python file (relative to the design file), ``module:attr``, or a list of them. Each one's name
is then a level the ``algorithm`` factor may take; a design without an ``algorithm`` factor runs
them. A run of one carries the file's path and SHA-256 to the worker that runs it, which loads
the file itself and refuses it if it changed; the SHA-256 (not the path) is part of the run's
identity, so edited code makes new runs. The sweep directory's ``design.toml`` records each as
``{name, source, sha256}``, which ``report`` reads without the file.

``detail = true`` (optional) makes a sweep of the design store each run's stuck map and
pickup events beside its summary row (as ``sweep --detail``); it changes no run.

A ``[replicate]`` table (optional) replaces the fixed ``runs`` by adaptive replication: each
design cell runs until the means of a measure are as precise as asked
(:mod:`epuck_swarm.replicate`); ``runs`` may then be left out (it is ``max_runs``).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import itertools
import json
import math
import typing
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from . import files
from .config import SHARED_SECTIONS
from .errors import ConfigError, read_toml
from .plan import WORLD_FACTORS
from .replicate import Replicate, parse_replicate
from .runspec import RunSpec, section_type
from .seeding import SAMPLE, check_seed, stream
from .validation import is_file_field, is_integer

#: The algorithms.md §6 factors: always part of a configuration's identity (defaults filled in), so
#: a design that leaves one out and one that lists its default describe the same runs.
CORE_FACTORS = (
    "algorithm",
    "backend",
    "distribution",
    "size",
    "density",
    "ratio",
    "tau",
    "swarm_density",
)

#: RunSpec fields that are not factors (``steps`` and ``record_every`` are top-level keys).
_NOT_FACTORS = ("params", "steps", "record_every", "controller", "controller_sha256")
#: Configuration keys that locate a run's controller code but are not its identity (the
#: code's SHA-256 is): a design moved with its controller file plans the same runs.
_NOT_IDENTITY = ("controller",)

TOP_KEYS = (
    "from",
    "runs",
    "steps",
    "seed",
    "record_every",
    "description",
    "same_seeds",
    "sample",
    "detail",
    "replicate",
    "controller",
    "factors",
)

_HINTS = typing.get_type_hints(RunSpec)

#: The factor key of a design started from checkpoints: which checkpoint a run starts from.
FROM = "from"


@functools.cache
def factor_keys() -> tuple[str, ...]:
    """Every RunSpec field usable as a factor, core factors first (new fields join freely)."""
    extra = [
        f.name
        for f in dataclasses.fields(RunSpec)
        if f.name not in CORE_FACTORS and f.name not in _NOT_FACTORS
    ]
    return CORE_FACTORS + tuple(extra)


def _is_param(key: str) -> bool:
    parts = key.split(".")
    return len(parts) == 3 and parts[0] == "param" and all(parts)


def _order(key: str) -> tuple[int, str]:
    keys = factor_keys()
    return (keys.index(key), "") if key in keys else (len(keys), key)


def _kind(value: Any) -> str:
    """A factor level's kind: a bool is not a number here, an int and a float are both."""
    if isinstance(value, bool):
        return "bool"
    return "number" if isinstance(value, int | float) else type(value).__name__


def _normalise(key: str, value: Any, where: str) -> Any:
    """One factor value, typed like its RunSpec field (ints become floats for float fields)."""
    if isinstance(value, dict | list):
        raise ConfigError(where, value, "a list of scalars (string, number or boolean)")
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(where, value, "a finite number")
    hint = _HINTS.get(key)
    if hint is float and is_integer(value):
        return float(value)
    return value


@dataclass(frozen=True)
class Configuration:
    """One cell of the design: factor values (defaults filled for the core factors).

    Attributes:
        values: ``(key, value)`` pairs in canonical key order; keys as in the design file.
        steps: trial length.
        record_every: time-series period.
    """

    values: tuple[tuple[str, Any], ...]
    steps: int
    record_every: int

    def as_dict(self) -> dict[str, Any]:
        """The factor values by key."""
        return dict(self.values)

    def canonical(self) -> str:
        """The identity of the configuration as compact, sorted JSON (what seeds hash)."""
        factors = {k: v for k, v in self.values if k not in _NOT_IDENTITY}
        body = {"factors": factors, "steps": self.steps, "record_every": self.record_every}
        return json.dumps(body, sort_keys=True, separators=(",", ":"))

    @property
    def config_id(self) -> str:
        """A short content hash naming the configuration (stable across designs)."""
        return hashlib.sha256(self.canonical().encode()).hexdigest()[:12]

    def spec(self) -> RunSpec:
        """The RunSpec of this configuration (validated; raises ConfigError).

        Started from a checkpoint (a ``from`` value), it is the checkpoint's own with the
        configuration's parameters and steps (``branch.branch_spec``).
        """
        kw: dict[str, Any] = {}
        params: dict[str, dict[str, Any]] = {}
        for key, value in self.values:
            if _is_param(key):
                _, section, name = key.split(".")
                params.setdefault(section, {})[name] = value
            else:
                kw[key] = value
        if FROM in kw:
            from . import branch, checkpoint

            return branch.branch_spec(checkpoint.peek(kw[FROM], FROM), params, self.steps)
        return RunSpec(**kw, steps=self.steps, record_every=self.record_every, params=params)

    def label(self) -> str:
        """A readable one-line description."""
        return " ".join(f"{k}={v}" for k, v in self.values)


def world_levels(path: str, listed: dict[str, Any]) -> dict[str, Any]:
    """The core factors a world file sets (distribution, size, density, ratio), as levels.

    ``listed`` holds the design's own levels of them for this configuration: each must be
    the world's (a ConfigError naming ``factors.<key>`` and both values otherwise).
    """
    from .plan import check_against_world

    factors = check_against_world(listed, path, lambda key: f"factors.{key}")
    out = factors.as_dict()
    if math.isnan(out["ratio"]):  # a world without items: r is undefined, the default stays
        del out["ratio"]
    return {k: float(v) if _HINTS.get(k) is float else v for k, v in out.items()}


def configuration_of(spec: RunSpec) -> Configuration:
    """The Configuration whose :meth:`~Configuration.spec` is ``spec`` (its canonical form).

    The core factors are always present; ``world`` when set; every parameter the run uses
    as ``param.<section>.<name>``, with the value its dataclass resolved (so ``10`` and
    ``10.0`` for a float field name the same configuration, and the same run ids). Parameters
    of another algorithm's section, which the run ignores, are dropped, as a design drops
    them.
    """
    values: dict[str, Any] = {}
    for key in CORE_FACTORS:
        value = getattr(spec, key)
        values[key] = float(value) if _HINTS.get(key) is float else value
    if spec.world is not None:
        values["world"] = spec.world
    if spec.controller is not None:
        values["controller"] = spec.controller
        values["controller_sha256"] = spec.controller_sha256
    resolved = spec.resolved()
    for section, names in spec.params.items():
        if section not in resolved:
            continue
        for name in names:
            values[f"param.{section}.{name}"] = resolved[section][name]
    items = tuple(sorted(values.items(), key=lambda kv: _order(kv[0])))
    return Configuration(items, spec.steps, spec.record_every)


@dataclass(frozen=True)
class Run:
    """One planned run: a configuration, its index and the seed derived from both.

    Attributes:
        run_id: hex id, unique per (base seed, configuration, index); names the result part.
        config: the configuration.
        index: run index within the configuration, 0-based.
        seed: the trial seed, in [0, 2**63).
    """

    run_id: str
    config: Configuration
    index: int
    seed: int


def _prefix(base_seed: int, config: Configuration, tag: str = "") -> Any:
    return hashlib.sha256(f"epuck-swarm/run/v1|{base_seed}|{config.canonical()}|{tag}".encode())


def without(config: Configuration, keys: tuple[str, ...]) -> Configuration:
    """``config`` with the factors ``keys`` left out: what a paired run's seed hashes."""
    return Configuration(
        tuple(kv for kv in config.values if kv[0] not in keys), config.steps, config.record_every
    )


def _paired_tag(keys: tuple[str, ...]) -> str:
    return "same_seeds=" + ",".join(keys) + "|" if keys else ""


def _finish(prefix: Any, index: int) -> tuple[str, int]:
    h = prefix.copy()
    h.update(str(index).encode())
    digest = h.digest()
    return digest[:10].hex(), int.from_bytes(digest[:8], "big") & (2**63 - 1)


def derive(base_seed: int, config: Configuration, index: int) -> tuple[str, int]:
    """The run id and seed of run ``index`` of ``config``.

    SHA-256 of the base seed, the canonical configuration and the index: the seed is the
    first 8 bytes reduced into [0, 2**63), the id the first 10 bytes in hex.
    """
    return _finish(_prefix(base_seed, config), index)


@dataclass(frozen=True)
class ControllerSource:
    """A controller a design loads (its ``controller`` key): name, file or module, SHA-256.

    Attributes:
        name: the controller's name, a level of the ``algorithm`` factor.
        source: the file's absolute path, or ``module:attr``.
        sha256: the SHA-256 of the code it was planned with.
    """

    name: str
    source: str
    sha256: str | None

    def items(self) -> tuple[tuple[str, Any], ...]:
        """The configuration values that take this controller to a worker."""
        return (("controller", self.source), ("controller_sha256", self.sha256))


@dataclass(frozen=True)
class Design:
    """A parsed design: factors, runs per configuration, trial length, base seed.

    Attributes:
        factors: ``(key, values)`` pairs in canonical key order; values in file order.
        runs: runs per configuration.
        steps: trial length of every run.
        seed: base seed mixed into every run's seed.
        record_every: time-series period (the RunSpec default, 200, if not given).
        description: free text.
        same_seeds: factors whose levels share seeds (sorted; empty: every configuration
            has its own seeds).
        sample: run only this many configurations of the full factorial, drawn uniformly
            (None: all of them).
        start: checkpoints every run starts from (the ``from`` key; empty: none). Each
            configuration then runs once from each, its world, swarm and algorithm the
            checkpoint's, so the levels of a fault factor are paired on one state.
        detail: a sweep of it also stores each run's stuck map and pickup events
            (``results/detail/``; the ``detail`` key, as ``sweep --detail``).
        replicate: adaptive replication (the ``[replicate]`` table; ``runs`` is then its
            ``max_runs``); None: every configuration runs ``runs`` times.
        controllers: the controllers its ``controller`` key loads.
    """

    factors: tuple[tuple[str, tuple[Any, ...]], ...]
    runs: int
    steps: int
    seed: int = 0
    record_every: int = RunSpec.record_every
    description: str = ""
    same_seeds: tuple[str, ...] = ()
    sample: int | None = None
    start: tuple[str, ...] = ()
    detail: bool = False
    replicate: Replicate | None = None
    controllers: tuple[ControllerSource, ...] = ()

    @property
    def n_configurations(self) -> int:
        """Configurations before dropping duplicates (the product of the level counts)."""
        return math.prod(len(v) for _, v in self.factors)

    def configurations(self) -> list[Configuration]:
        """The configurations this design runs: all of :meth:`factorial`, or its sample.

        The sample is drawn from the factorial without the ``same_seeds`` factors, so that
        paired levels (the two backends of ``compare``) run with every sampled configuration:
        the first ``sample`` positions of a permutation of that factorial, from the base
        seed's SAMPLE stream. The result keeps the factorial's order.
        """
        full = self.factorial()
        if self.sample is None:
            return full
        drawn = self.sampled_from()
        order = stream(self.seed, SAMPLE).permutation(len(drawn))[: self.sample]
        chosen = {drawn[i].values for i in order.tolist()}
        return [c for c in full if without(c, self.same_seeds).values in chosen]

    def sampled_from(self) -> list[Configuration]:
        """The configurations a ``sample`` is drawn from.

        The factorial without the paired (``same_seeds``) factors, each configuration
        without them too.
        """
        paired = set(self.same_seeds)
        unpaired = tuple(kv for kv in self.factors if kv[0] not in paired)
        return [
            without(c, self.same_seeds)
            for c in dataclasses.replace(self, factors=unpaired).factorial()
        ]

    def factorial(self) -> list[Configuration]:
        """The cross product in deterministic order (the first factor varies slowest).

        A controller parameter applies only to its own algorithm: on the others it is dropped,
        and the duplicates this makes are removed (the first one is kept), so crossing
        ``param.honey_bee.t_wait`` with three algorithms does not repeat the naive runs.
        """
        if self.start:
            return self._branches()
        keys = [k for k, _ in self.factors]
        defaults = {k: getattr(RunSpec, k) for k in CORE_FACTORS if k not in keys}
        order = sorted([*keys, *defaults], key=_order)
        owner = {
            k: k.split(".")[1]
            for k in keys
            if _is_param(k) and k.split(".")[1] not in SHARED_SECTIONS
        }
        seen: set[tuple] = set()
        out = []
        code = {c.name: c.items() for c in self.controllers}
        for combo in itertools.product(*(v for _, v in self.factors)):
            values = dict(defaults)
            values.update(zip(keys, combo, strict=True))
            if values.get("world") is not None:  # its factors are the world file's
                listed = {k: values[k] for k in keys if k in WORLD_FACTORS}
                values.update(world_levels(values["world"], listed))
            algorithm = values["algorithm"]
            items = tuple((k, values[k]) for k in order if k not in owner or owner[k] == algorithm)
            if algorithm in code:
                items = tuple(sorted(items + code[algorithm], key=lambda kv: _order(kv[0])))
            if items not in seen:
                seen.add(items)
                out.append(Configuration(items, self.steps, self.record_every))
        return out

    def _branches(self) -> list[Configuration]:
        """Each checkpoint crossed with the factors; the core factors are the checkpoint's."""
        from . import checkpoint

        keys = [k for k, _ in self.factors]
        out = []
        for path in self.start:
            spec = checkpoint.peek(path, FROM).header["spec"]
            core = {k: spec[k] for k in CORE_FACTORS}
            for combo in itertools.product(*(v for _, v in self.factors)):
                values = {**core, FROM: path, **dict(zip(keys, combo, strict=True))}
                items = tuple(sorted(values.items(), key=lambda kv: _order(kv[0])))
                out.append(Configuration(items, self.steps, self.record_every))
        return out

    def runs_of(self, configs: list[Configuration] | None = None) -> Iterator[Run]:
        """Every planned run, configuration by configuration."""
        tag = _paired_tag(self.same_seeds)
        for cfg in configs if configs is not None else self.configurations():
            prefix = _prefix(self.seed, cfg, tag)
            seeds = _prefix(self.seed, without(cfg, self.same_seeds)) if tag else prefix
            for i in range(self.runs):
                run_id, seed = _finish(prefix, i)
                yield Run(run_id, cfg, i, _finish(seeds, i)[1] if tag else seed)

    def run_of(self, config: Configuration, index: int) -> Run:
        """Run ``index`` of ``config``: the run :meth:`runs_of` yields at that place."""
        return self.runs_from(config)(index)

    def runs_from(self, config: Configuration) -> typing.Callable[[int], Run]:
        """A function from an index to that run of ``config`` (the hashing prefix made once)."""
        tag = _paired_tag(self.same_seeds)
        prefix = _prefix(self.seed, config, tag)
        seeds = _prefix(self.seed, without(config, self.same_seeds)) if tag else prefix

        def run(index: int) -> Run:
            run_id, seed = _finish(prefix, index)
            return Run(run_id, config, index, _finish(seeds, index)[1] if tag else seed)

        return run

    def paired(self, keys: tuple[str, ...]) -> Design:
        """This design with the levels of ``keys`` sharing seeds (added to ``same_seeds``)."""
        return dataclasses.replace(self, same_seeds=tuple(sorted({*self.same_seeds, *keys})))

    def with_factor(self, key: str, values: tuple[Any, ...]) -> Design:
        """This design with factor ``key`` set to ``values`` (added if it was missing)."""
        factors = dict(self.factors)
        factors[key] = tuple(values)
        return dataclasses.replace(
            self, factors=tuple(sorted(factors.items(), key=lambda kv: _order(kv[0])))
        )

    def check(self) -> None:
        """Validate every factor value against RunSpec, one factor at a time.

        Combinations are checked when they run (a failing one is recorded, not fatal), but
        for a world factor crossed with a level of distribution, size, density or ratio
        that is not every listed world's own (a world file sets them).

        Raises:
            ConfigError: naming the factor and the allowed values.
        """
        listed = dict(self.factors)
        for world in listed.get("world", ()):
            for key in WORLD_FACTORS:
                for value in listed.get(key, ()):
                    world_levels(world, {key: value})
        code = {c.name: dict(c.items()) for c in self.controllers}
        for key, values in self.factors:
            for value in values:
                try:
                    if _is_param(key):
                        _, section, name = key.split(".")
                        kw: dict[str, Any] = (
                            {} if section in SHARED_SECTIONS else {"algorithm": section}
                        )
                        kw |= code.get(kw.get("algorithm", ""), {})
                        RunSpec(**kw, params={section: {name: value}})
                    else:
                        extra = code.get(value, {}) if key == "algorithm" else {}
                        RunSpec(**{key: value}, **extra)
                except ConfigError as e:
                    raise ConfigError(f"factors.{key}", value, e.allowed) from None

    def notes(self) -> list[str]:
        """What the design's runs switch to give a controller what it needs, once each.

        Raises:
            ConfigError: naming ``factors.<setting>`` for a configuration whose controller
                cannot run with its level of a setting (``ControllerSpec.needs``).
        """
        from . import registry
        from .plan import meet_needs

        algorithms = dict(self.factors).get("algorithm", (RunSpec.algorithm,))
        needy = {a for a in algorithms if isinstance(a, str) and registry.get(a).needs}
        if not needy or self.start:
            return []
        out: dict[str, None] = {}
        for config in self.configurations():
            if config.as_dict().get("algorithm") not in needy:
                continue
            try:
                out.update(dict.fromkeys(meet_needs(config.spec())[1]))
            except ConfigError as e:
                raise ConfigError(f"factors.param.{e.field}", e.value, e.allowed) from None
        return list(out)

    def warnings(self) -> list[str]:
        """Controller-parameter factors that no algorithm of the design reads, one line each.

        Such a factor's levels change no run (a run ignores another algorithm's parameters),
        so whoever listed them most likely meant that algorithm to run too.
        """
        from .runspec import unused_sections

        algorithms = dict(self.factors).get("algorithm", (RunSpec.algorithm,))
        out = []
        for key, _ in self.factors:
            if _is_param(key) and unused_sections(algorithms, [key.split(".")[1]]):
                out.append(
                    f'factors."{key}" not used: the design\'s algorithms are '
                    f"{', '.join(map(str, algorithms))}, not {key.split('.')[1]}"
                )
        return out

    def to_toml(self) -> str:
        """The design as canonical TOML (what a sweep directory keeps as ``design.toml``)."""
        data: dict[str, Any] = {
            "runs": self.runs,
            "steps": self.steps,
            "seed": self.seed,
            "record_every": self.record_every,
            "description": self.description,
        }
        if self.same_seeds:
            data["same_seeds"] = list(self.same_seeds)
        if self.sample is not None:
            data["sample"] = self.sample
        if self.start:
            data["from"] = list(self.start)
        if self.detail:
            data["detail"] = True
        if self.replicate is not None:
            data["replicate"] = self.replicate.as_table()
        if self.controllers:
            data["controller"] = [
                {k: v for k, v in dataclasses.asdict(c).items() if v is not None}
                for c in self.controllers
            ]
        data["factors"] = {key: list(values) for key, values in self.factors}
        return files.toml_text(data)


def _positive_int(data: dict, key: str, default: int | None, where: str) -> int:
    value = data.get(key, default)
    if value is None:
        raise ConfigError(f"{where}: {key}", "missing", "an integer >= 1")
    if not is_integer(value) or value < 1:
        raise ConfigError(f"{where}: {key}", value, "an integer >= 1")
    return value


def parse_design(data: dict[str, Any], where: str = "design", root: Path | None = None) -> Design:
    """A Design from parsed TOML data; one-line ConfigErrors for every problem.

    Args:
        data: the TOML document as a dict.
        where: how to name the source in errors (the file name).
        root: directory that relative ``world`` paths are relative to.
    """
    for key in data:
        if key not in TOP_KEYS:
            raise ConfigError(f"{where}: {key}", data[key], "a key among " + ", ".join(TOP_KEYS))
    replicate = None
    if "replicate" in data:
        replicate = parse_replicate(data["replicate"], where, data.get("runs"))
        runs = replicate.max_runs
    else:
        runs = _positive_int(data, "runs", None, where)
    steps = _positive_int(data, "steps", None, where)
    record_every = _positive_int(data, "record_every", RunSpec.record_every, where)
    seed = check_seed(data.get("seed", 0), f"{where}: seed")
    factors = data.get("factors", {})
    if not isinstance(factors, dict):
        raise ConfigError(f"{where}: factors", factors, "a table [factors]")
    allowed = factor_keys()
    parsed = []
    for key, values in factors.items():
        field = f"{where}: factors.{key}"
        if key not in allowed and not _is_param(key):
            raise ConfigError(
                field,
                values,
                "a factor among " + ", ".join(allowed) + ' or "param.<section>.<name>"',
            )
        if not isinstance(values, list) or not values:
            raise ConfigError(field, values, "a non-empty list of values")
        values = [_normalise(key, v, field) for v in values]
        if len({_kind(v) for v in values}) > 1:  # one column type in every results batch
            raise ConfigError(
                field, values, "levels of one kind: all numbers, all strings or all booleans"
            )
        if key == "world":
            values = [
                str(
                    Path(str(v))
                    if Path(str(v)).is_absolute() or root is None
                    else (root / str(v)).resolve()
                )
                for v in values
            ]
        elif _is_param(key) and root is not None:
            values = [_beside(root, key, v) for v in values]
        if len(set(map(repr, values))) != len(values):
            raise ConfigError(field, values, "a list without repeated values")
        parsed.append((key, tuple(values)))
    controllers = _controllers(data.get("controller", []), f"{where}: controller", root)
    if controllers and not any(k == "algorithm" for k, _ in parsed):
        parsed.append(("algorithm", tuple(c.name for c in controllers)))
    parsed.sort(key=lambda kv: _order(kv[0]))
    design = Design(
        factors=tuple(parsed),
        runs=runs,
        steps=steps,
        seed=seed,
        record_every=record_every,
        description=str(data.get("description", "")),
        same_seeds=_same_seeds(data.get("same_seeds", []), f"{where}: same_seeds"),
        detail=_detail(data.get("detail", False), f"{where}: detail"),
        replicate=replicate,
        controllers=tuple(c for c in controllers if c.source),
    )
    if "from" in data and replicate is not None:
        raise ConfigError(
            f"{where}: replicate",
            "a table",
            "none with from (each configuration runs once from each checkpoint)",
        )
    if "from" in data:
        design = _from_checkpoints(design, data, where, root)
    if "sample" not in data:
        return design
    total = len(design.sampled_from())
    sample = data["sample"]
    if not is_integer(sample) or not 1 <= sample <= total:
        raise ConfigError(
            f"{where}: sample", sample, f"an integer in [1, {total}] (the design's configurations)"
        )
    return dataclasses.replace(design, sample=sample)


def _from_checkpoints(
    design: Design, data: dict[str, Any], where: str, root: Path | None
) -> Design:
    """A design started from the checkpoints of its ``from`` key, checked."""
    from . import branch, checkpoint

    value = data["from"]
    paths = [value] if isinstance(value, str) else value
    if not isinstance(paths, list) or not paths or not all(isinstance(p, str) for p in paths):
        raise ConfigError(f"{where}: from", value, "a checkpoint file or a list of them")
    resolved = []
    for p in paths:
        path = Path(p) if Path(p).is_absolute() or root is None else (root / p).resolve()
        ck = checkpoint.peek(path, f"{where}: from")
        if design.steps <= ck.t:
            raise ConfigError(f"{where}: steps", design.steps, f"more than {path.name}'s {ck.t}")
        resolved.append(str(path))
    if design.runs != 1:
        raise ConfigError(
            f"{where}: runs",
            design.runs,
            "1 with from (a checkpoint's random streams fix its future; list more "
            "checkpoints to repeat a configuration)",
        )
    for key, values in design.factors:
        if not (_is_param(key) and branch.branchable(*key.split(".")[1:])):
            raise ConfigError(
                f"{where}: factors.{key}",
                list(values),
                "a fault or noise factor with from (param.<field> for "
                f"{branch.BRANCHABLE_TEXT}): the world, swarm and algorithm are the "
                "checkpoint's",
            )
    if design.same_seeds:
        raise ConfigError(f"{where}: same_seeds", list(design.same_seeds), "none with from")
    return dataclasses.replace(design, start=tuple(resolved))


def _beside(root: Path, key: str, value: Any) -> Any:
    """A ``param.*`` level naming a file (a field marked ``FILE``), taken from the design's folder.

    A relative path is the design's, as its ``world`` and ``controller`` keys are, when the
    file is there; otherwise it stays as written (a name the field knows, such as a shipped
    script's, or a path its own check will refuse).
    """
    _, section, name = key.split(".")
    if not isinstance(value, str) or Path(value).is_absolute():
        return value
    try:
        if not is_file_field(section_type(section), name):
            return value
    except ConfigError:  # an unknown section: the design's check names it
        return value
    there = root / value
    return str(there.resolve()) if there.is_file() else value


def _controllers(value: Any, where: str, root: Path | None) -> list[ControllerSource]:
    """The ``controller`` key: files (relative to ``root``), ``module:attr`` or names.

    A file or module is loaded now (the registry hashes it); a ``{name, source, sha256}``
    table, as a sweep directory's ``design.toml`` records one, is taken as written and
    loaded only by the processes that run it. A plain name (an installed plugin's) loads
    nothing and has no source.
    """
    from . import loading, registry

    entries = value if isinstance(value, list) else [value]
    out = []
    for entry in entries:
        if isinstance(entry, dict):
            name, source, sha = entry.get("name"), entry.get("source"), entry.get("sha256")
            if set(entry) - {"name", "source", "sha256"} or not (
                isinstance(name, str) and isinstance(source, str)
            ):
                raise ConfigError(where, entry, "a table {name, source, sha256}")
            out.append(ControllerSource(name, source, sha if isinstance(sha, str) else None))
            continue
        if not isinstance(entry, str) or not entry:
            raise ConfigError(where, entry, "a Python file, module:attr, or a list of them")
        ref = entry
        if loading.is_file_ref(ref) and root is not None and not Path(ref).is_absolute():
            ref = str((root / ref).resolve())
        spec = registry.resolve(ref, field=where)
        origin = registry.portable(spec.name)
        if origin is None:  # a built-in's or a plugin's name: found by name everywhere
            out.append(ControllerSource(spec.name, "", None))
        else:
            out.append(ControllerSource(spec.name, origin.source, origin.sha256))
    names = [c.name for c in out]
    if len(set(names)) != len(names):
        raise ConfigError(where, names, "controllers of different names")
    return out


def _detail(value: Any, where: str) -> bool:
    """The ``detail`` key: true or false."""
    if not isinstance(value, bool):
        raise ConfigError(where, value, "true or false")
    return value


def _same_seeds(value: Any, where: str) -> tuple[str, ...]:
    """The ``same_seeds`` keys: a list of factor names (core factors or ``param.*``)."""
    allowed = factor_keys()
    if not isinstance(value, list) or not all(isinstance(k, str) for k in value):
        raise ConfigError(where, value, 'a list of factor names, e.g. ["backend"]')
    for key in value:
        if key not in allowed and not _is_param(key):
            raise ConfigError(
                where,
                key,
                "factor names among " + ", ".join(allowed) + ' or "param.<section>.<name>"',
            )
    return tuple(sorted(set(value)))


def load_design(path: str | Path) -> Design:
    """Read and parse a design file."""
    path = Path(path)
    data = read_toml(path, "design file", "DESIGN")
    return parse_design(data, where=path.name, root=path.parent)
