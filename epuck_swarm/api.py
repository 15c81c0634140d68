"""The Python API: run a configuration, step a trial, sweep a design, from a notebook or script.

``import epuck_swarm as es`` gives these by name (``es.run``, ``es.start``, ``es.run_sweep``,
``es.read_results``); docs/python-api.md walks through them. A configuration is given as
``epuck-swarm run`` takes it: a scenario or world file, keyword arguments named as the
``run`` flags (``algorithm``, ``backend``, ``size``, ...), ``params`` by section, and
``controller`` for a controller from a file, a module or a ``ControllerSpec`` built in the
notebook itself.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from . import registry
from .errors import ConfigError
from .registry import ControllerSpec
from .runspec import RunSpec

#: The keyword arguments :func:`spec` takes: every RunSpec field.
SPEC_FIELDS = tuple(f.name for f in dataclasses.fields(RunSpec))


def _from_source(source: str | os.PathLike) -> tuple[dict[str, Any], int | None]:
    """A scenario file's RunSpec keys and seed, or a world file as ``world``."""
    from epuck_swarm.worlds.scenario import load_scenario

    path = Path(source)
    if path.suffix.lower() == ".toml":
        scenario = load_scenario(path)
        return dict(scenario.spec), scenario.seed
    if not path.is_file():
        raise ConfigError("source", str(source), "an existing scenario (.toml) or world file")
    return {"world": str(path)}, None


def spec(source: str | os.PathLike | None = None, **config: Any) -> RunSpec:
    """The checked configuration of a run: a scenario or world file, then the keywords.

    Args:
        source: a scenario file (``.toml``) or a world file (``epuck-swarm world generate``);
            its keys are the defaults the keywords override.
        **config: RunSpec fields by name (``algorithm``, ``backend``, ``size``, ``density``,
            ``ratio``, ``tau``, ``swarm_density``, ``steps``, ``record_every``, ``world``,
            ``controller``, ``params``). ``params`` is merged with the file's by section.
            ``controller`` may be a ``ControllerSpec`` object: it is registered by its name.

    Raises:
        ConfigError: an unknown keyword or a bad value, naming it and the allowed values.
    """
    kw, _ = _from_source(source) if source is not None else ({}, None)
    return _spec(kw, config)


def _spec(kw: dict[str, Any], config: dict[str, Any]) -> RunSpec:
    for key in config:
        if key not in SPEC_FIELDS:
            raise ConfigError(key, config[key], "a keyword among " + ", ".join(SPEC_FIELDS))
    params = {k: dict(v) for k, v in kw.pop("params", {}).items()}
    for section, values in (config.pop("params", None) or {}).items():
        params.setdefault(section, {}).update(values)
    controller = config.get("controller")
    if isinstance(controller, ControllerSpec):
        _register(controller)
        config["controller"] = None
        config.setdefault("algorithm", controller.name)
    if config.get("controller") is not None or config.get("algorithm") is not None:
        kw.pop("algorithm", None)
        kw.pop("controller", None)
    kw.update({k: v for k, v in config.items() if v is not None})
    return RunSpec(**kw, params=params)


def _register(spec: ControllerSpec) -> None:
    """Know a notebook's ControllerSpec by its name; one redefined in a later cell replaces it.

    A name that a built-in, a plugin or a file already has is a one-line NameClash.
    """
    if spec.name in registry.names():
        if registry.get(spec.name) is spec:
            return
        if registry.origin(spec.name).kind == registry.REGISTERED:
            registry.unregister(spec.name)  # the same cell run again: its new definition
    registry.register(spec)


@dataclass(frozen=True)
class RunResult:
    """One finished run, as a notebook wants it.

    Attributes:
        seed: the seed it ran with (the same seed gives the same run, on any machine).
        finals: the run's final values: ``E_P``, ``E_NP``, items delivered and present,
            robots, wall time, the motion totals and the algorithm's own measures.
        series: the time series, one row per sample (``t`` in steps, ``E_P``, ``E_NP``,
            ``tau``, ``state:<name>`` and ``role:<name>`` shares, ...), a pandas DataFrame.
        config: the fully resolved configuration (defaults included, the controller's
            origin and file hash too), as every result records it.
        spec: the RunSpec that ran.
        result: the engine's :class:`~epuck_swarm.trial.TrialResult`.
    """

    seed: int
    finals: dict[str, Any]
    series: Any
    config: dict[str, Any]
    spec: RunSpec
    result: Any

    def row(self) -> dict[str, Any]:
        """The run as one flat result row, the columns ``run --out`` writes to Parquet."""
        from .results import to_row

        return to_row(self.result)


def series_frame(series: dict[str, list]) -> Any:
    """A recorder's time series as a DataFrame: the columns with one value per sample."""
    import pandas as pd

    n = len(series["t"])
    return pd.DataFrame({k: list(v) for k, v in series.items() if len(v) == n})


def run(
    source: str | os.PathLike | None = None,
    *,
    seed: int | None = None,
    progress: bool = False,
    **config: Any,
) -> RunResult:
    """Run one trial of a configuration and return its finals, series and configuration.

    Args:
        source: a scenario or world file (see :func:`spec`).
        seed: the trial's seed; default the scenario's ``seed``, else 0.
        progress: show a progress bar with rate and ETA on stderr.
        **config: RunSpec fields by name (see :func:`spec`).

    Returns:
        The :class:`RunResult`.
    """
    from .seeding import check_seed
    from .trial import Trial

    kw, file_seed = _from_source(source) if source is not None else ({}, None)
    run_spec = _spec(kw, config)
    seed = check_seed(seed if seed is not None else (file_seed or 0), "seed")
    bar = None
    if progress:
        from .cli.common import progress_bar

        bar = progress_bar(run_spec.steps, f"{run_spec.algorithm}/{run_spec.backend}", True)
    try:
        result = Trial.build(run_spec, seed).run(progress=bar.update if bar else None)
    finally:
        if bar is not None:
            bar.close()
    return RunResult(
        seed=seed,
        finals=result.final(),
        series=series_frame(result.series),
        config=result.config,
        spec=run_spec,
        result=result,
    )


def start(source: str | os.PathLike | None = None, *, seed: int | None = None, **config: Any):
    """A trial built and ready to step by hand (``trial.step()``, ``trial.robots()``).

    Args:
        source: a scenario or world file (see :func:`spec`).
        seed: the trial's seed; default the scenario's ``seed``, else 0.
        **config: RunSpec fields by name.

    Returns:
        The :class:`~epuck_swarm.trial.Trial` at step 0.
    """
    from .seeding import check_seed
    from .trial import Trial

    kw, file_seed = _from_source(source) if source is not None else ({}, None)
    run_spec = _spec(kw, config)
    return Trial.build(run_spec, check_seed(seed if seed is not None else (file_seed or 0)))


def run_sweep(
    design: Any,
    out: str | os.PathLike,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = False,
) -> Any:
    """Run every unfinished run of a design into the sweep directory ``out`` (resumable).

    Args:
        design: a design file, its contents as a dict (as the TOML reads; relative paths
            are then relative to the working directory), or a parsed
            :class:`~epuck_swarm.design.Design`.
        out: the sweep directory; :func:`~epuck_swarm.results.read_results` reads it.
        workers: local worker processes (default: the usable CPUs; 1: this process).
        scheduler: a Dask scheduler's address, or ``local`` for a LocalCluster.
        progress: a progress bar on stderr.

    Returns:
        The :class:`~epuck_swarm.sweep.SweepSummary` (planned, skipped, ok, failed, ...).
    """
    from . import sweep
    from .design import Design, load_design, parse_design

    source = None
    if isinstance(design, Design):
        plan = design
    elif isinstance(design, dict):
        plan = parse_design(design, where="design", root=Path.cwd())
    else:
        source = Path(design)
        plan = load_design(source)
    plan.check()
    bar = None
    hooks: dict[str, Any] = {}
    if progress:
        from tqdm import tqdm

        def on_start(planned: int, skipped: int) -> None:
            nonlocal bar
            bar = tqdm(total=planned, initial=skipped, desc="sweep", unit="run")

        hooks = {"on_start": on_start, "on_result": lambda run, row: bar and bar.update(1)}
    try:
        return sweep.run_sweep(
            plan, out, workers=workers, scheduler=scheduler, source=source, **hooks
        )
    finally:
        if bar is not None:
            bar.close()
