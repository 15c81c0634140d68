"""Result rows and Parquet files: one row per run, readable with plain pandas.

A row holds the full resolved configuration (flattened, ``cfg.<section>.<name>``), the seed,
backend, algorithm, final efficiencies, the time mapping, the wall time, the time series
as list columns (``series.t``, ``series.E_P``, ...), and the run's motion totals
(:mod:`epuck_swarm.motion`): ``stuck_share``, ``pickups_per_robot_step``, ``failed_grips``,
``round_trip_steps`` and the rest as columns, per-state shares as
``stuck_share_by_state.<state>``, the stuck map as the list columns ``stuck_cells``
(flat cell ``x * size + y``) and ``stuck_counts``, and the totals the algorithm declares
(``ControllerSpec.measures``: the honey bee's ``dances``, ``recruits`` and site qualities).
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import pandas as pd

from . import files
from .trial import TrialResult

#: Bumped whenever the meaning or layout of a column changes.
SCHEMA_VERSION = 2


def flatten(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested dicts as dotted keys; lists and other values kept as they are."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


def to_row(result: TrialResult, **extra: Any) -> dict[str, Any]:
    """One Parquet row for a run."""
    row: dict[str, Any] = {
        "schema_version": SCHEMA_VERSION,
        "algorithm": result.algorithm,
        "backend": result.backend,
        "seed": result.seed,
        "E_P": result.E_P,
        "E_NP": result.E_NP,
        "n_robots": result.n_robots,
        "items_P": result.items_P,
        "items_NP": result.items_NP,
        "delivered_P": result.delivered_P,
        "delivered_NP": result.delivered_NP,
        "step_seconds": result.step_seconds,
        "wall_seconds": result.wall_seconds,
    }
    cfg = dict(result.config)
    row["config_json"] = json.dumps(cfg, sort_keys=True, default=str)
    for k, v in flatten(cfg).items():
        row[f"cfg.{k}"] = v if not isinstance(v, list | tuple) else json.dumps(v)
    for k, v in result.series.items():
        row[f"series.{k}"] = list(v)
    for k, v in flatten(result.motion).items():
        row[k] = list(v) if isinstance(v, list | tuple) else v
    row.update(result.measures)
    row.update(extra)
    return row


def write_parquet(rows: Iterable[dict[str, Any]], path: str | os.PathLike) -> Path:
    """Write rows to ``path`` atomically (a temporary file, then a rename)."""
    frame = pd.DataFrame(list(rows))
    return files.write_with(path, lambda f: frame.to_parquet(f, index=False))


def read_results(directory: str | os.PathLike, kind: str = "parts") -> pd.DataFrame:
    """Every part of a sweep directory as one DataFrame (empty if there is none).

    Args:
        directory: a sweep directory (``epuck-swarm sweep --out``), or any folder of
            Parquet files (searched recursively; hidden temporary files are ignored).
        kind: ``parts`` (finished runs) or ``errors`` (runs that raised); if the folder has
            no such subfolder, the folder itself is read.
    """
    root = Path(directory)
    sweep_dir = any((root / d).exists() for d in ("parts", "errors", "design.toml"))
    base = root / kind if sweep_dir else root
    if not base.is_dir() or (kind == "errors" and not sweep_dir):
        return pd.DataFrame()
    files = sorted(p for p in base.rglob("*.parquet") if not p.name.startswith("."))
    if not files:
        return pd.DataFrame()
    frames = [pd.read_parquet(p) for p in files]
    return pd.concat(frames, ignore_index=True, sort=False)
