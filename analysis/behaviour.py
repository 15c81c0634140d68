"""Behavioural measures (SPEC 7): τ(t), E_P^t, E_NP^t and the honey bee's time budgets.

Time series live in ``series.*`` list columns, one entry per sample at the times in
``series.t``. Columns with one entry per event instead (``series.pickup_*``) are not time
series and are ignored here. The time budgets ``series.t_wait``, ``series.t_recruitment`` and
their ``*_per_item`` forms are cumulative (the share so far), so a run's value is its last
sample; they are absent for algorithms that neither wait nor recruit, and from older results.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

CORE_SERIES = ("tau", "E_P", "E_NP")
BUDGETS = ("t_wait", "t_recruitment", "t_wait_per_item", "t_recruitment_per_item")


def _is_list(v) -> bool:
    return v is not None and not isinstance(v, float | str) and hasattr(v, "__len__")


def series_columns(df: pd.DataFrame) -> list[str]:
    """Names (without ``series.``) of the per-sample series: lists as long as ``series.t``."""
    if "series.t" not in df.columns or df.empty:
        return []
    lengths = df["series.t"].map(len)
    out = []
    for c in df.columns:
        if not c.startswith("series.") or c == "series.t":
            continue
        ok = df[c].map(_is_list)
        if ok.any() and (df.loc[ok, c].map(len) == lengths[ok]).all():
            out.append(c[len("series.") :])
    return out


def mean_series(
    df: pd.DataFrame, by: Sequence[str] = ("variant",), columns: Sequence[str] | None = None
) -> pd.DataFrame:
    """Series averaged over runs at each sample time, per group (long form).

    Returns columns ``by..., t, runs, <column>...``; NaN samples (E_P with no P item) are
    left out of a mean, and a run missing a column does not count for it (except state and
    role shares: a state a run never visited has share 0 in it).
    """
    columns = [c for c in (columns or series_columns(df)) if f"series.{c}" in df.columns]
    records = []
    for _, row in df.iterrows():
        t = np.asarray(row["series.t"], dtype=float)
        base = {k: row[k] for k in by}
        block = pd.DataFrame({"t": t})
        for c in columns:
            v = row[f"series.{c}"]
            ok = _is_list(v) and len(v) == len(t)
            # a state or role never seen in a run has share 0 there, not "unknown"
            share = c.startswith(("state:", "role:"))
            block[c] = np.asarray(v, dtype=float) if ok else (0.0 if share else np.nan)
        for k, val in base.items():
            block[k] = val
        records.append(block)
    if not records:
        return pd.DataFrame(columns=[*by, "t", "runs", *columns])
    long = pd.concat(records, ignore_index=True)
    g = long.groupby([*by, "t"], sort=True)
    out = g[columns].mean()
    out.insert(0, "runs", g.size())
    return out.reset_index()


def final_budgets(df: pd.DataFrame) -> pd.DataFrame:
    """Each run's last sample of the time-budget series present (empty if none is)."""
    have = [b for b in BUDGETS if f"series.{b}" in df.columns]
    out = pd.DataFrame(index=df.index)
    for b in have:
        out[b] = df[f"series.{b}"].map(
            lambda v: float(v[-1]) if _is_list(v) and len(v) and v[-1] is not None else np.nan
        )
    return out


def budget_table(
    df: pd.DataFrame, by: Sequence[str] = ("variant", "distribution", "ratio")
) -> pd.DataFrame:
    """Mean final t_wait, t_recruitment (and per item) per group, over runs that record them."""
    budgets = final_budgets(df)
    if budgets.empty or budgets.columns.empty:
        return pd.DataFrame()
    frame = pd.concat([df[list(by)], budgets], axis=1)
    frame = frame[budgets.notna().any(axis=1)]
    if frame.empty:
        return pd.DataFrame()
    g = frame.groupby(list(by), sort=True)
    out = g[list(budgets.columns)].mean()
    out.insert(0, "runs", g.size())
    return out.reset_index()
