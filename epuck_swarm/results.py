"""Result rows and reading them back: one row per run, as a pandas DataFrame.

A row holds the full resolved configuration (flattened, ``cfg.<section>.<name>``), the seed,
backend, algorithm, final efficiencies, the time mapping, the wall time, the time series
as list columns (``series.t``, ``series.E_P``, ...), and the run's motion totals
(:mod:`epuck_swarm.motion`): ``stuck_share``, ``pickups_per_robot_step``, ``failed_grips``,
``round_trip_steps`` and the rest as columns, per-state shares as
``stuck_share_by_state.<state>``, the stuck map as the list columns ``stuck_cells``
(flat cell ``x * size + y``) and ``stuck_counts``, and the totals the algorithm declares
(``ControllerSpec.measures``: the honey bee's ``dances``, ``recruits`` and site qualities).

A sweep stores these rows split (:mod:`epuck_swarm.store`): the configuration once per
configuration, the stuck map and pickup events only on request. :func:`read_results` puts
the requested columns back together with one ``pyarrow.dataset`` scan per table.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow as pa
import pyarrow.dataset as pads
import pyarrow.parquet as pq

from . import files, store
from .errors import ConfigError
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


#: What ``kind`` may be: the summary rows (``parts`` is the same, its older name), the
#: configurations, the per-run detail (``--detail``) and the runs that raised.
KINDS = ("summary", "parts", "configs", "detail", "errors")
#: Columns that hold one value per configuration, read as categoricals.
DICTIONARY_COLUMNS = ("design_config",)
#: What :func:`read_results` reads, in its errors.
RESULTS_DIRECTORY = (
    "a sweep directory (epuck-swarm sweep --out) or a folder of Parquet result files"
)
#: The command that converts a sweep directory of one Parquet part per run.
CONVERT = "epuck-swarm convert-results"


def is_legacy(directory: str | os.PathLike) -> bool:
    """Whether ``directory`` is a sweep directory of one part per run (``parts/``, ``errors/``)."""
    d = Path(directory)
    return any(
        (d / kind).is_dir() and next((d / kind).glob("*/*.parquet"), None) is not None
        for kind in ("parts", "errors")
    )


def refuse_legacy(directory: str | os.PathLike) -> None:
    """A one-line ConfigError for a sweep directory in the per-run-part layout."""
    if is_legacy(directory):
        raise ConfigError(
            "DIR",
            str(directory),
            f"a sweep directory with results/ (this one has one part per run under parts/; "
            f"convert it with: {CONVERT} {directory})",
        )


def read_results(
    directory: str | os.PathLike,
    kind: str = "summary",
    columns: Sequence[str] | None = None,
    field: str = "results directory",
) -> pd.DataFrame:
    """A sweep's result rows as one DataFrame (empty for a sweep with no finished run yet).

    Args:
        directory: a sweep directory (``epuck-swarm sweep --out``), or any folder of
            Parquet files (searched recursively; hidden temporary files are ignored).
        kind: ``summary`` (finished runs; ``parts`` is the same), ``configs`` (one row per
            resolved configuration), ``detail`` (stuck maps and pickup events of the runs
            swept with ``--detail``) or ``errors`` (runs that raised and have not finished
            since; the last error of each).
        columns: the columns to read (None: all of the table). A name ending in ``*`` is a
            prefix (``series.*``). Summary rows get the configuration's columns
            (``cfg.*``, ``config_json``) joined back when they are asked for, and all of
            them when ``columns`` is None. Columns no row has are left out.
        field: how errors name ``directory`` (a command's argument, ``RESULTS``).

    Raises:
        ConfigError: ``kind`` is not one of :data:`KINDS`; ``directory`` does not exist, is a
            file, or is a folder without a Parquet file; or it has the older
            one-part-per-run layout (the message names the command that converts it).
    """
    if kind not in KINDS:
        raise ConfigError("kind", kind, ", ".join(KINDS))
    root = Path(directory)
    if not root.is_dir():
        why = (
            "this is a file: read a run --out file with pandas.read_parquet"
            if (root.exists())
            else "this path does not exist"
        )
        raise ConfigError(field, str(root), f"{RESULTS_DIRECTORY} ({why})")
    if (root / store.RESULTS).is_dir():
        return _read_store(root, "summary" if kind == "parts" else kind, columns)
    refuse_legacy(root)
    if (root / "design.toml").is_file() or kind != "summary" and kind != "parts":
        return pd.DataFrame()  # a sweep directory before its first row; a folder has no errors
    paths = sorted(p for p in root.rglob("*.parquet") if not p.name.startswith("."))
    if not paths:
        raise ConfigError(field, str(root), f"{RESULTS_DIRECTORY} (this one holds none)")
    return _scan(paths, columns)


def _order(name: str) -> tuple[int, str]:
    """A column's place: scalars, factors, series, other totals, configuration; then by name.

    The files' own order is the order in which rows happened to land (which algorithm's run
    came first), so a pattern's columns are put in this order, the same for any worker count.
    """
    if name.startswith(("cfg.", "config_json")):
        return 4, name
    for rank, prefix in ((1, "factor."), (2, "series.")):
        if name.startswith(prefix):
            return rank, name
    return (3 if "." in name else 0), name


def _wanted(names: Sequence[str], columns: Sequence[str] | None) -> list[str]:
    """The names among ``names`` that ``columns`` selects (patterns ending in ``*``)."""
    if columns is None:
        return sorted(names, key=_order)
    out = []
    for c in columns:
        if c.endswith("*"):
            out += sorted((n for n in names if n.startswith(c[:-1])), key=_order)
        elif c in names:
            out.append(c)
    return list(dict.fromkeys(out))


def _scan(paths: Sequence[Path], columns: Sequence[str] | None) -> pd.DataFrame:
    """One dataset scan of Parquet files whose schemas may differ (unified, nulls filled)."""
    if not paths:
        return pd.DataFrame()
    schema = pa.unify_schemas([_schema(p) for p in paths], promote_options="permissive")
    schema = pa.schema([f for f in schema if f.name != "__index_level_0__"])
    names = _wanted(schema.names, columns)
    # Columns with one value per configuration are read dictionary-encoded (categoricals):
    # the design's canonical JSON is 300 bytes, a million times over otherwise.
    shared = [
        n for n in DICTIONARY_COLUMNS if n in names and pa.types.is_string(schema.field(n).type)
    ]
    fmt = pads.ParquetFileFormat(read_options=pads.ParquetReadOptions(dictionary_columns=shared))
    schema = pa.schema(
        [f.with_type(pa.dictionary(pa.int32(), f.type)) if f.name in shared else f for f in schema]
    )
    dataset = pads.dataset([str(p) for p in paths], schema=schema, format=fmt)
    return dataset.to_table(columns=names).to_pandas(types_mapper=_arrow_lists)


def _schema(path: Path) -> pa.Schema:
    """A Parquet file's schema; a file that is none is a one-line error naming it."""
    try:
        return pq.read_schema(path)
    except (pa.ArrowException, OSError) as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise ConfigError("results file", str(path), f"a readable Parquet file ({first})") from None


def _arrow_lists(typ: pa.DataType) -> pd.ArrowDtype | None:
    """List columns stay Arrow arrays in pandas (``pd.ArrowDtype``), not one object per cell.

    A cell still reads as a Python list (``row["series.t"]``); a million rows of twenty
    series would otherwise be twenty million numpy arrays, gigabytes of object headers.
    """
    return pd.ArrowDtype(typ) if pa.types.is_list(typ) or pa.types.is_large_list(typ) else None


def _read_store(root: Path, kind: str, columns: Sequence[str] | None) -> pd.DataFrame:
    if kind in ("configs", "detail"):
        frame = _scan(store.table_files(root, kind), columns)
        key = "config_hash" if kind == "configs" else "run_id"
        if key in frame.columns:
            frame = frame.drop_duplicates(key, keep="last").reset_index(drop=True)
        return frame
    if kind == "errors":
        frame = _scan(store.table_files(root, "errors"), columns and [*columns, "run_id"])
        if frame.empty:
            return frame
        done = store.read_ids(store.table_files(root, "summary"))
        frame = frame.drop_duplicates("run_id", keep="last")
        frame = frame[~frame["run_id"].isin(done)].reset_index(drop=True)
        return frame if columns is None or "run_id" in columns else frame.drop(columns="run_id")
    # A pattern (``cfg.*``) also matches the per-run configuration columns the summary keeps
    # (``cfg.world_meta.*``, ``cfg.fault_log.*``), so it is asked of both tables.
    own = (
        None
        if columns is None
        else [c for c in columns if not store.is_config_column(c) or c.endswith("*")]
    )
    want_config = columns is None or any(
        store.is_config_column(c) or c.startswith(store.CONFIG_PREFIX) and c.endswith("*")
        for c in columns
    )
    if want_config and own is not None:
        own = [*own, "config_hash"]
    frame = _scan(store.table_files(root, "summary"), own)
    if not want_config or frame.empty or "config_hash" not in frame.columns:
        return frame
    configs = read_results(root, "configs", None if columns is None else ["config_hash", *columns])
    if configs.empty:
        return frame
    # One column at a time by position (a merge would copy every summary column); the
    # configuration's JSON is a categorical, one string per configuration, not per row.
    where = pd.Index(configs["config_hash"]).get_indexer(frame["config_hash"])
    known = where >= 0
    added: dict[str, Any] = {}
    for c in configs.columns:
        if c in ("config_hash", "config_id") or c in frame.columns:
            continue
        if c == store.CONFIG_JSON:
            added[c] = pd.Categorical.from_codes(
                where, categories=pd.Index(configs[c].astype(object))
            )
        else:
            values = configs[c].take(where.clip(min=0)).reset_index(drop=True)
            added[c] = values.where(pd.Series(known)) if not known.all() else values
    joined = pd.concat([frame, pd.DataFrame(added, index=frame.index)], axis=1)
    if columns is not None and "config_hash" not in columns:
        joined = joined.drop(columns="config_hash")
    return joined
