"""What a study directory shows: ``best.toml``, ``trials.parquet`` and the two plots.

Each file is rewritten whole and atomically (a temporary file, then a rename) from the Optuna
storage, which stays the one record of the study: a killed tuner leaves either the old file
or the new one, never half of one.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any, cast

import pandas as pd

from .. import files
from ..results import write_parquet
from .study import Study

BEST = "best.toml"
DEFAULTS = "defaults.toml"
TRIALS = "trials.parquet"
HISTORY_PNG = "history.png"
IMPORTANCES_PNG = "importances.png"

#: Trial user attributes a tuner sets (see :mod:`epuck_swarm.tuning.runner`).
ATTRS = ("values", "E_P", "E_NP", "config_id", "start", "retry_of", "error")


def best_toml(
    study: Study,
    values: dict[str, Any],
    *,
    number: int,
    value: float,
    default_value: float | None,
    source: str,
) -> str:
    """A scenario file (``epuck-swarm run`` accepts it) with a trial's parameters.

    Its ``seed`` and ``runs`` reproduce the tuning runs when the study's seeds are
    consecutive; the header says how to score it on fresh seeds instead, which is the
    estimate to report (the tuning seeds favour the trial that was picked on them).
    """
    default = "n/a" if default_value is None else f"{default_value:.6g}"
    header = [
        f"Written by epuck-swarm tune from {source}: its best trial, number {number}.",
        f"objective {study.objective.text()} = {value:.6g} on seeds {list(study.seeds)} "
        f"(the defaults: {default} on the same seeds).",
        "Tuned: " + ", ".join(f"{k} = {files.toml_scalar(v)}" for k, v in values.items()) + ".",
        "Score it on fresh seeds, not the tuning ones, beside defaults.toml, e.g.:",
        f"  epuck-swarm run {BEST} --seed 1000 --runs 30 --json",
    ]
    return scenario_toml(study, values, header, "Tuned")


def defaults_toml(study: Study, default_value: float | None, source: str) -> str:
    """The same scenario at the study's defaults: what ``best.toml`` is compared with."""
    default = "n/a" if default_value is None else f"{default_value:.6g}"
    header = [
        f"Written by epuck-swarm tune from {source}: its defaults, untuned.",
        f"objective {study.objective.text()} = {default} on seeds {list(study.seeds)}.",
        f"Score it on the same fresh seeds as {BEST}, e.g.:",
        f"  epuck-swarm run {DEFAULTS} --seed 1000 --runs 30 --json",
    ]
    return scenario_toml(study, study.defaults(), header, "Defaults")


#: The scenario keys of a study's configuration that ``best.toml`` and ``defaults.toml`` set.
SCENARIO_KEYS = (
    "algorithm",
    "backend",
    "distribution",
    "size",
    "density",
    "ratio",
    "tau",
    "swarm_density",
    "steps",
    "record_every",
)


def scenario_toml(study: Study, values: dict[str, Any], header: list[str], what: str) -> str:
    """A scenario file of the study's configuration with the tuned keys at ``values``.

    Args:
        study: the study (its configuration and seeds).
        values: the tuned keys' values.
        header: the comment lines the file starts with (without ``#``).
        what: the first word of the scenario's description.
    """
    spec = study.configuration(values).spec()
    seeds = list(study.seeds)
    consecutive = seeds == list(range(seeds[0], seeds[0] + len(seeds)))
    if not consecutive:
        header = [*header, f"the tuning seeds {seeds} are not consecutive: one run of the first"]
    data: dict[str, Any] = {
        "description": f"{what} ({study.description})" if study.description else what
    }
    data.update((key, getattr(spec, key)) for key in SCENARIO_KEYS)
    if spec.world is not None:
        data["world"] = str(Path(spec.world).resolve())
    data["seed"] = seeds[0]
    data["runs"] = len(seeds) if consecutive else 1
    if spec.params:
        data["params"] = {k: dict(sorted(v.items())) for k, v in sorted(spec.params.items())}
    return files.toml_text(data, header)


def write_scenario(out: Path, name: str, text: str) -> Path:
    """Write ``best.toml`` or ``defaults.toml`` atomically."""
    path = Path(out) / name
    return files.write_text(path, text)


def trials_frame(study: Study, trials: list, superseded: set[int]) -> pd.DataFrame:
    """One row per Optuna trial: number, state, value, per-seed values, parameters.

    ``superseded`` trials (unfinished, retried under a new number) are kept and flagged.
    """
    rows = []
    for t in trials:
        row: dict[str, Any] = {
            "number": t.number,
            "state": t.state.name,
            "value": t.value,
            "superseded": t.number in superseded,
        }
        for d in study.space:
            row[d.key] = t.params.get(d.key)
        for a in ATTRS:
            row[a] = t.user_attrs.get(a)
        row["seeds"] = list(study.seeds)
        row["datetime_start"] = t.datetime_start
        row["datetime_complete"] = t.datetime_complete
        row["duration_seconds"] = t.duration.total_seconds() if t.duration is not None else None
        rows.append(row)
    frame = pd.DataFrame(rows)
    for key in [d.key for d in study.space]:  # one dtype per column (Parquet needs it)
        if key in frame and frame[key].map(type).nunique() > 1:
            frame[key] = frame[key].astype(str)
    return frame


def write_trials(out: Path, study: Study, trials: list, superseded: set[int]) -> Path:
    """Write ``trials.parquet`` atomically."""
    frame = trials_frame(study, trials, superseded)
    rows = cast("list[dict[str, Any]]", frame.to_dict("records"))  # the column names are str
    return write_parquet(rows, Path(out) / TRIALS)


def _save_png(fig, path: Path) -> None:
    """A figure as a PNG, written atomically like the other outputs."""
    files.write_with(path, lambda f: fig.savefig(f, format="png", dpi=120, bbox_inches="tight"))


def write_plots(out: Path, ostudy, default_value: float | None) -> tuple[list[Path], list[str]]:
    """Optuna's optimisation history and parameter importances as PNGs (matplotlib).

    The history also shows the defaults' value as a dashed line. Importances need at least
    two finished trials whose values differ; otherwise the plot is skipped with a note.

    Returns:
        The files written and notes about the ones skipped.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import optuna
    from matplotlib.figure import Figure
    from optuna.visualization import matplotlib as ovm

    written, notes = [], []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        ax = ovm.plot_optimization_history(ostudy)
        if default_value is not None:
            ax.axhline(default_value, color="grey", linestyle="--", label="defaults")
            ax.legend(loc="best")
        path = Path(out) / HISTORY_PNG
        fig = ax.figure
        assert isinstance(fig, Figure)  # optuna draws on a pyplot figure of its own
        _save_png(fig, path)
        plt.close(fig)
        written.append(path)
        values = {
            t.value
            for t in ostudy.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
        }
        if len(values) < 2:
            notes.append(
                f"{IMPORTANCES_PNG} not written: it needs two finished trials with different values"
            )
            return written, notes
        try:
            ax = ovm.plot_param_importances(ostudy)
        except (ValueError, RuntimeError, ZeroDivisionError) as e:
            notes.append(f"{IMPORTANCES_PNG} not written: {str(e).splitlines()[0]}")
            return written, notes
        path = Path(out) / IMPORTANCES_PNG
        fig = ax.figure
        assert isinstance(fig, Figure)
        _save_png(fig, path)
        plt.close(fig)
        written.append(path)
    return written, notes
