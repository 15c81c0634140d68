"""``epuck-swarm show``: E_P(t), E_NP(t) and τ(t) of result files, mean and band over runs.

RESULTS are ``run --out`` Parquet files, sweep directories or folders of Parquet files; their
rows are pooled, optionally filtered (``--where``), grouped (by the algorithm variant, and by
backend when there are several) and drawn as one figure by :mod:`epuck_swarm.analysis.timeseries`.
"""

from __future__ import annotations

import sys
from pathlib import Path

from ..errors import ConfigError
from .common import check_output_file, print_json

RESULTS_ALLOWED = "a run --out Parquet file, a sweep directory or a folder of Parquet files"
#: Image formats matplotlib writes without extra packages.
SUFFIXES = (".png", ".pdf", ".svg")


def add_parser(sub) -> None:
    """Register the ``show`` subcommand."""
    from epuck_swarm.analysis.bands import BANDS

    p = sub.add_parser(
        "show",
        help="plot E_P(t), E_NP(t) and tau(t) of result files (mean and band over runs)",
        description="Draw E_P(t), E_NP(t) and tau(t), the mean over runs with a band, from "
        "run --out Parquet files or sweep directories, as one image. Runs are grouped by "
        "algorithm (and backend, when the results hold both).",
    )
    p.add_argument(
        "results",
        nargs="+",
        type=Path,
        metavar="RESULTS",
        help="run --out Parquet files, sweep directories or folders of Parquet files",
    )
    p.add_argument(
        "--out",
        type=Path,
        metavar="FILE.png",
        help="the image (.png, .pdf or .svg; default: show_<first RESULTS name>.png)",
    )
    p.add_argument(
        "--by",
        metavar="COLUMN[,COLUMN...]",
        help="group runs by these columns, e.g. variant,ratio (default: variant, "
        "plus backend when there are several)",
    )
    p.add_argument(
        "--where",
        action="append",
        default=[],
        metavar="COLUMN=VALUE",
        help="keep only runs with this value, e.g. ratio=0.2 or distribution=gaussian (repeatable)",
    )
    p.add_argument(
        "--band",
        default="sd",
        metavar="|".join(BANDS),
        help="the band around the mean: "
        + "; ".join(f"{k}: {v}" for k, v in BANDS.items()).replace("%", "%%")
        + " (default sd)",
    )
    p.add_argument("--title", help="the figure title (default: what the runs cover)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--quiet", action="store_true", help="print nothing")
    p.set_defaults(func=cmd_show)


def load_rows(paths: list[Path]):
    """All result rows of ``paths`` as one frame; a missing or unreadable path is an error."""
    import pandas as pd

    from ..results import read_results

    frames = []
    for path in paths:
        if path.is_dir():
            rows = read_results(path, field="RESULTS")
        elif path.is_file():
            try:
                rows = pd.read_parquet(path)
            except Exception as e:  # noqa: BLE001  (pyarrow raises several types)
                first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
                raise ConfigError("RESULTS", str(path), f"{RESULTS_ALLOWED} ({first})") from None
        else:
            raise ConfigError("RESULTS", str(path), RESULTS_ALLOWED)
        if rows.empty:
            raise ConfigError("RESULTS", str(path), f"{RESULTS_ALLOWED}, with at least one run")
        if "series.t" not in rows.columns:
            raise ConfigError(
                "RESULTS", str(path), f"{RESULTS_ALLOWED}, with time series (series.t)"
            )
        frames.append(rows)
    return pd.concat(frames, ignore_index=True, sort=False)


def _select(df, where: list[str]):
    """Rows matching every ``COLUMN=VALUE`` of ``where`` (numbers compared as numbers)."""
    import pandas as pd

    for cond in where:
        key, sep, value = cond.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ConfigError("--where", cond, "COLUMN=VALUE, e.g. ratio=0.2")
        if key not in df.columns:
            raise ConfigError("--where", cond, f"a column of the results: {_columns(df)}")
        col = df[key]
        if pd.api.types.is_numeric_dtype(col):
            try:
                mask = (col - float(value)).abs() < 1e-9
            except ValueError:
                raise ConfigError("--where", cond, f"a number for {key}") from None
        else:
            mask = col.astype(str) == value
        df = df[mask]
        if df.empty:
            raise ConfigError(
                "--where",
                cond,
                f"a value that some runs have; {key} has "
                f"{sorted(map(str, col.dropna().unique()))[:12]}",
            )
    return df.reset_index(drop=True)


def _columns(df) -> str:
    from epuck_swarm.analysis.frame import FACTORS

    keys = ["variant", "algorithm", *FACTORS, "steps", "seed"]
    return ", ".join(k for k in keys if k in df.columns)


def _group_by(df, by: str | None) -> list[str]:
    if by is None:
        keys = ["variant"]
        if "backend" in df.columns and df["backend"].nunique() > 1:
            keys.append("backend")
        return keys
    keys = [k.strip() for k in by.split(",") if k.strip()]
    bad = [k for k in keys if k not in df.columns]
    if not keys or bad:
        raise ConfigError("--by", by, f"columns of the results: {_columns(df)}")
    return keys


def _out_path(args) -> Path:
    out = args.out or Path(f"show_{args.results[0].stem or 'results'}.png")
    if out.suffix.lower() not in SUFFIXES:
        raise ConfigError("--out", str(out), "FILE.png, FILE.pdf or FILE.svg")
    return check_output_file(out)


def _foot(df) -> str:
    """The time mapping of continuous runs, if any (grid steps are the source's)."""
    if "backend" not in df.columns or "step_seconds" not in df.columns:
        return ""
    cont = df[df["backend"] == "continuous"]
    if cont.empty:
        return ""
    return (
        f"continuous: one step = {float(cont['step_seconds'].iloc[0]):.3f} s of simulated "
        "time; grid: one step = one cell move"
    )


def cmd_show(args) -> int:
    """Read, filter, group, reduce and draw."""
    from epuck_swarm.analysis.frame import describe_levels, tidy
    from epuck_swarm.analysis.timeseries import (
        BANDS,
        MEASURES,
        group_label,
        plot_bands,
        series_bands,
    )

    if args.band not in BANDS:
        raise ConfigError("--band", args.band, ", ".join(BANDS))
    out = _out_path(args)
    df = _select(tidy(load_rows(args.results)), args.where)
    by = _group_by(df, args.by)
    bands = series_bands(df, by, band=args.band)
    runs = df.groupby(by, sort=False).size()
    runs = {k[0] if isinstance(k, tuple) and len(by) == 1 else k: int(v) for k, v in runs.items()}
    title = args.title if args.title is not None else describe_levels(df)
    try:
        plot_bands(bands, by, runs, out, title=title, band=args.band, foot=_foot(df))
    except OSError as e:
        raise ConfigError("--out", str(out), f"a writable file ({e.strerror or e})") from None
    groups = []
    for keys, band in bands.groupby(by, sort=False):
        key = keys[0] if isinstance(keys, tuple) and len(by) == 1 else keys
        last = band.iloc[-1]
        groups.append(
            {
                "group": group_label(key, by, runs.get(key, 0)),
                "runs": runs.get(key, 0),
                "t_last": float(last["t"]),
                "final": {m: float(last[m]) for m in MEASURES},
            }
        )
    if args.json:
        print_json(
            {
                "plot": str(out),
                "title": title,
                "runs": len(df),
                "by": by,
                "band": args.band,
                "groups": groups,
            }
        )
    elif not args.quiet:
        for group in groups:
            finals = ", ".join(f"{m} = {v:.3f}" for m, v in group["final"].items())
            print(f"{group['group']}: at t = {group['t_last']:g}, {finals}", file=sys.stderr)
        print(f"plot: {out}", file=sys.stderr)
    return 0
