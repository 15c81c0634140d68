"""Study files (TOML): what to tune, on which configuration, scored how and on which seeds.

A study names the configuration with the keys of a scenario file (``algorithm``,
``backend``, ``distribution``, ``size``, ``density``, ``ratio``, ``tau``, ``swarm_density``,
``steps``, ``record_every``, ``world = "FILE"``, ``[params.<section>]``) or starts from one
(``scenario = "FILE"``, whose keys the study's own override); ``seeds``, the list every
trial is scored on (common random numbers: trials differ only in their parameters, so the
sampler compares like with like); ``objective``; ``trials`` (the default for ``--trials``);
``sampler`` (``tpe``, the default, ``cmaes`` or ``random``) seeded from ``seed``;
``startup_trials`` (random trials before TPE models the results); and ``[search]``.

The values of the configuration are the *defaults* of the study: the point every result is
compared with, tried as the first trial when it lies inside the search space.

Everything is checked here, before any run: an unknown key or parameter, a parameter of
another algorithm, an empty range, and a range whose ends the parameter's dataclass refuses
(the trial's whole configuration is built at both ends) are one-line ConfigErrors.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from epuck_swarm.worlds.scenario import SPEC_KEYS, load_scenario

from ..config import SHARED_SECTIONS
from ..design import Configuration, Run, configuration_of
from ..errors import ConfigError, read_toml
from ..plan import world_keywords
from ..runspec import RunSpec, check_table, unused_sections
from ..seeding import check_seed
from ..validation import is_integer
from .objective import Objective, parse_objective
from .space import Dimension, parse_dimension

SAMPLERS = ("tpe", "cmaes", "random")
TOP_KEYS = (
    *SPEC_KEYS,
    "scenario",
    "params",
    "description",
    "seeds",
    "objective",
    "trials",
    "sampler",
    "seed",
    "startup_trials",
    "search",
)
#: Keys a ``[search]`` table may tune besides ``param.<section>.<name>``.
SEARCHABLE = ("tau",)


def _param_key(key: str) -> tuple[str, str] | None:
    parts = key.split(".")
    if len(parts) == 3 and parts[0] == "param" and all(parts):
        return parts[1], parts[2]
    return None


def run_id(config: Configuration, seed: int) -> str:
    """The id of the run of ``config`` on ``seed`` (a content hash: the same run, one id)."""
    text = f"epuck-swarm/tune-run/v1|{config.canonical()}|{seed}"
    return hashlib.sha256(text.encode()).hexdigest()[:20]


@dataclass(frozen=True)
class Study:
    """A parsed, checked study.

    Attributes:
        base: RunSpec keyword arguments of the defaults (``params`` included).
        seeds: the seeds every trial is scored on.
        objective: what is maximised.
        space: the tuned keys and their ranges, in file order.
        trials: the default number of finished trials (``--trials``), or None.
        sampler: tpe, cmaes or random.
        seed: the sampler's seed (trial k's sampler is seeded from it and k).
        startup_trials: random trials before TPE (or CMA-ES) takes over.
        description: free text.
        warnings: what the study sets that no run reads (another algorithm's parameters).
    """

    base: dict[str, Any]
    seeds: tuple[int, ...]
    objective: Objective
    space: tuple[Dimension, ...]
    trials: int | None = None
    sampler: str = "tpe"
    seed: int = 0
    startup_trials: int = 10
    description: str = ""
    warnings: tuple[str, ...] = ()

    def spec(self, values: dict[str, Any] | None = None) -> RunSpec:
        """The RunSpec of a trial: the defaults with the tuned keys set to ``values``."""
        kw = dict(self.base)
        params = {k: dict(v) for k, v in kw.pop("params", {}).items()}
        for key, value in (values or {}).items():
            pk = _param_key(key)
            if pk is None:
                kw[key] = value
            else:
                params.setdefault(pk[0], {})[pk[1]] = value
        return RunSpec(**kw, params=params)

    def defaults(self) -> dict[str, Any]:
        """The value of every tuned key at the study's defaults."""
        spec, resolved = self.spec(), self.spec().resolved()
        out = {}
        for d in self.space:
            pk = _param_key(d.key)
            out[d.key] = getattr(spec, d.key) if pk is None else resolved[pk[0]][pk[1]]
        return out

    def start(self) -> dict[str, Any] | None:
        """The defaults as Optuna parameters, if every one lies in its range (else None)."""
        out = {}
        for d, value in zip(self.space, self.defaults().values(), strict=True):
            inside, value = d.contains(value)
            if not inside:
                return None
            out[d.key] = value
        return out

    def configuration(self, values: dict[str, Any] | None = None) -> Configuration:
        """The canonical configuration of a trial (the defaults with ``values`` set).

        Every tuned key is set explicitly, so the defaults and a trial that lands on them
        are one configuration and share their runs.
        """
        return configuration_of(self.spec({**self.defaults(), **(values or {})}))

    def runs(self, values: dict[str, Any] | None = None) -> list[Run]:
        """A trial's runs: its configuration on every seed of the study."""
        config = self.configuration(values)
        return [Run(run_id(config, s), config, i, s) for i, s in enumerate(self.seeds)]

    def identity(self) -> str:
        """What a trial's value means: the study minus ``trials`` and ``description``.

        A study directory holds the trials of one identity; a rerun with another one
        (a new range, seed list or objective) would mix incomparable values.
        """
        body = {
            "defaults": self.configuration().canonical(),
            "seeds": list(self.seeds),
            "objective": self.objective.text(),
            "sampler": self.sampler,
            "seed": self.seed,
            "startup_trials": self.startup_trials,
            "search": [
                [d.key, d.kind, d.low, d.high, d.log, d.step, list(d.choices)] for d in self.space
            ],
        }
        return json.dumps(body, sort_keys=True, separators=(",", ":"))


def _int_at_least(data: dict, key: str, lo: int, where: str) -> int | None:
    v = data.get(key)
    if v is None:
        return None
    if not is_integer(v) or v < lo:
        raise ConfigError(f"{where}: {key}", v, f"an integer >= {lo}")
    return v


def _or(value: int | None, default: int) -> int:
    return default if value is None else value


def _seeds(value: object, where: str) -> tuple[int, ...]:
    field = f"{where}: seeds"
    if not isinstance(value, list) or not value:
        raise ConfigError(
            field,
            "missing" if value is None else value,
            "a non-empty list of seeds, e.g. [1, 2, 3]",
        )
    seeds = tuple(check_seed(s, field) for s in value)
    if len(set(seeds)) != len(seeds):
        raise ConfigError(field, value, "a list without repeated seeds")
    return seeds


def _base(data: dict, where: str, root: Path) -> dict[str, Any]:
    """The defaults: the scenario's keys, then the study's own."""
    base: dict[str, Any] = {"params": {}}
    if "scenario" in data:
        path = Path(str(data["scenario"]))
        path = path if path.is_absolute() else root / path
        base = dict(load_scenario(path).spec)
    for key in SPEC_KEYS:
        if key in data:
            base[key] = data[key]
    if "world" in data:
        w = Path(str(data["world"]))
        base["world"] = str(w if w.is_absolute() else (root / w).resolve())
    base = world_keywords(base, lambda key: f"{where}: {key}")  # a world file's factors
    controller = data.get("controller")
    if isinstance(controller, str) and controller.endswith(".py"):
        c = Path(controller)
        base["controller"] = str(c if c.is_absolute() else (root / c).resolve())
    params = data.get("params", {})
    if not isinstance(params, dict) or not all(isinstance(v, dict) for v in params.values()):
        raise ConfigError(f"{where}: params", params, "tables [params.<section>]")
    for section, values in params.items():  # errors name the TOML table
        check_table(section, values, where)
    merged = {k: dict(v) for k, v in base.get("params", {}).items()}
    for section, values in params.items():
        merged.setdefault(section, {}).update(values)
    base["params"] = merged
    return base


def _study_field(error: ConfigError, where: str) -> str:
    """A RunSpec error's field as the study file spells it (``density``, ``params.x.y``)."""
    if error.field.startswith("--"):
        key = error.field[2:].replace("-", "_")
        return f"{where}: {'params' if key == 'param' else key}"
    return f"{where}: params.{error.field}"


def _check_ends(study: Study, where: str) -> None:
    """Build the whole trial configuration at each end of each range (and each choice)."""
    for d in study.space:
        for end, value in d.ends():
            try:
                study.spec({d.key: value})
            except ConfigError as e:
                inner = e.field.lstrip("-").replace("-", "_")
                note = "" if d.key.endswith(inner) else f" ({inner}: {e.value!r})"
                raise ConfigError(
                    f"{where}: search.{d.key}.{end}", value, e.allowed + note
                ) from None


def parse_study(data: dict[str, Any], where: str = "study", root: Path | None = None) -> Study:
    """A Study from parsed TOML; a one-line ConfigError for every problem.

    Args:
        data: the TOML document.
        where: how to name the file in errors.
        root: the directory relative ``scenario`` and ``world`` paths start from.
    """
    root = root or Path.cwd()
    for key in data:
        if key not in TOP_KEYS:
            raise ConfigError(f"{where}: {key}", data[key], "a key among " + ", ".join(TOP_KEYS))
    base = _base(data, where, root)
    kw = {k: v for k, v in base.items() if k != "params"}
    try:
        spec = RunSpec(**kw, params=base["params"])
    except ConfigError as e:
        raise ConfigError(_study_field(e, where), e.value, e.allowed) from None
    if spec.world is not None:
        from ..plan import resolve

        resolve(spec, 0)  # the world file read, its swarm checked
    objective = parse_objective(data.get("objective", "E_P"), f"{where}: objective")
    objective.check_steps(spec.steps, spec.record_every, f"{where}: objective")
    if "E_P" in objective.metrics() and spec.world is None and spec.ratio == 0:
        raise ConfigError(
            f"{where}: objective",
            objective.text(),
            "an objective without E_P when ratio = 0 (no P item: E_P is undefined, "
            "algorithms.md §10)",
        )
    sampler = data.get("sampler", "tpe")
    if sampler not in SAMPLERS:
        raise ConfigError(f"{where}: sampler", sampler, ", ".join(SAMPLERS))
    search = data.get("search")
    if not isinstance(search, dict) or not search:
        raise ConfigError(
            f"{where}: search",
            "missing" if search is None else search,
            "a [search] table with at least one range, e.g. "
            'tau = { type = "float", low = 0.0, high = 1.0 }',
        )
    unused = unused_sections([spec.algorithm], base["params"])
    study = Study(
        warnings=tuple(
            f"{where}: [params.{section}] not used: the algorithm is {spec.algorithm}, "
            f"not {section}"
            for section in unused
        ),
        base=base,
        seeds=_seeds(data.get("seeds"), where),
        objective=objective,
        space=tuple(_dimension(k, v, where, spec) for k, v in search.items()),
        trials=_int_at_least(data, "trials", 1, where),
        sampler=sampler,
        seed=check_seed(data.get("seed", 0), f"{where}: seed"),
        startup_trials=_or(_int_at_least(data, "startup_trials", 0, where), 10),
        description=str(data.get("description", "")),
    )
    _check_ends(study, where)
    return study


def _dimension(key: str, table: object, where: str, spec: RunSpec) -> Dimension:
    field = f"{where}: search.{key}"
    pk = _param_key(key)
    if pk is None and key not in SEARCHABLE:
        raise ConfigError(
            field, table, "a key among " + ", ".join(SEARCHABLE) + ' or "param.<section>.<name>"'
        )
    if pk is not None and pk[0] not in SHARED_SECTIONS and pk[0] != spec.algorithm:
        raise ConfigError(
            field,
            table,
            f"a parameter of {spec.algorithm} (the study's "
            f"algorithm) or of a shared section: " + ", ".join(SHARED_SECTIONS),
        )
    if pk is not None and pk[1] not in (names := spec.resolved()[pk[0]]):
        # Named here, not by the range check, which would blame the range's low end.
        raise ConfigError(
            f"{where}: search", key, f"a field of {pk[0]}: " + ", ".join(sorted(names))
        )
    return parse_dimension(key, table, field)


def load_study(path: str | Path) -> Study:
    """Read, parse and check a study file."""
    path = Path(path)
    data = read_toml(path, "study file", "STUDY")
    return parse_study(data, where=path.name, root=path.parent)
