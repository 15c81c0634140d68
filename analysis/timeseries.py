"""E_P(t), E_NP(t) and τ(t) over runs: the mean and a band at each sample time, and their plot.

A single run's curve says little about an algorithm: the thesis's figures 7.1-7.4 average 30
runs. This module reduces the ``series.*`` list columns of result rows to a mean and a band
per group and sample time, and draws them as one figure (one panel per measure, one colour
per group), for ``epuck-swarm show``.
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Sequence
from pathlib import Path
from typing import Any, TypeGuard

import numpy as np
import pandas as pd

from .bands import BANDS
from .frame import SYMBOLS

#: The measures drawn, in panel order, with their panel titles.
MEASURES = {"E_P": "E_P(t)", "E_NP": "E_NP(t)", "tau": "τ(t)"}
#: Group columns whose values are names, shown without ``column=``.
PLAIN = ("variant", "algorithm", "backend")


def _is_list(v: object) -> TypeGuard[Sequence[Any]]:
    return v is not None and not isinstance(v, float | str) and hasattr(v, "__len__")


def _fmt(v) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def long_series(df: pd.DataFrame, by: Sequence[str], columns: Sequence[str]) -> pd.DataFrame:
    """One row per run and sample time: ``run, by..., t, columns...``.

    A run whose list for a column is missing or of another length than ``series.t`` gets NaN
    there, and a NaN sample (E_P when the world has no P item) stays NaN: neither counts in
    a mean.
    """
    blocks = []
    for run, (_, row) in enumerate(df.iterrows()):
        t = np.asarray(row["series.t"], dtype=float)
        block = pd.DataFrame({"t": t})
        for c in columns:
            v = row.get(f"series.{c}")
            block[c] = (
                np.asarray([np.nan if x is None else x for x in v], dtype=float)
                if _is_list(v) and len(v) == len(t)
                else np.nan
            )
        for k in by:
            block[k] = row[k]
        block["run"] = run
        blocks.append(block)
    if not blocks:
        return pd.DataFrame(columns=["run", *by, "t", *columns])
    return pd.concat(blocks, ignore_index=True)


def series_bands(
    df: pd.DataFrame, by: Sequence[str], columns: Sequence[str] = tuple(MEASURES), band: str = "sd"
) -> pd.DataFrame:
    """The mean of each column over runs, per group and sample time, with its band.

    Args:
        df: result rows with ``series.t`` and ``series.<column>`` lists, and the ``by``
            columns.
        by: the columns that make a group (for example ``variant``).
        columns: the series to reduce.
        band: a key of :data:`BANDS`.

    Returns:
        Columns ``by..., t, runs, <c>, <c>_lo, <c>_hi`` for each column c; ``runs`` counts
        the runs with a sample at that time. Bands are clipped to [0, 1] (every measure
        here is a share) and equal the mean where fewer than two runs have a value.
    """
    if band not in BANDS:
        raise ValueError(f"band must be one of {', '.join(BANDS)}")
    long = long_series(df, by, columns)
    g = long.groupby([*by, "t"], sort=True)
    out = g[list(columns)].mean()
    out.insert(0, "runs", g.size())
    for c in columns:
        mean, n = out[c], g[c].count()
        if band == "range":
            lo, hi = g[c].min(), g[c].max()
        elif band in ("sd", "ci95"):
            sd = g[c].std(ddof=1)
            half = sd if band == "sd" else sd / np.sqrt(n) * _t975(n - 1)
            lo, hi = mean - half, mean + half
        else:
            lo, hi = mean, mean
        few = n < 2
        out[f"{c}_lo"] = np.clip(lo.where(~few, mean), 0.0, 1.0)
        out[f"{c}_hi"] = np.clip(hi.where(~few, mean), 0.0, 1.0)
    return out.reset_index()


def _t975(dof: pd.Series) -> pd.Series:
    """Student's t quantile 0.975 for each number of degrees of freedom (NaN below 1)."""
    from scipy.stats import t

    d = dof.astype(float)
    return pd.Series(np.where(d >= 1, t.ppf(0.975, d.clip(lower=1)), np.nan), index=dof.index)


def group_label(key, by: Sequence[str], runs: int) -> str:
    """A legend entry: the group's values and its number of runs.

    Algorithms and backends are shown by name, other columns as ``symbol=value``
    (``honey_bee, grid, r=0.2 (8 runs)``).
    """
    values = key if isinstance(key, tuple) else (key,)
    parts = [
        str(v) if k in PLAIN else f"{SYMBOLS.get(k, k)}={_fmt(v)}"
        for k, v in zip(by, values, strict=True)
    ]
    return f"{', '.join(parts)} ({runs} run{'s' if runs != 1 else ''})"


def plot_bands(
    bands: pd.DataFrame,
    by: Sequence[str],
    runs: dict,
    path: Path,
    *,
    title: str,
    band: str,
    foot: str = "",
) -> Path:
    """Draw :func:`series_bands` output: one panel per measure, one colour per group.

    Args:
        bands: the output of :func:`series_bands`.
        by: its group columns.
        runs: runs per group key (for the legend).
        path: the image file (its suffix picks the format: png, pdf or svg).
        title: the figure title.
        band: the band's key in :data:`BANDS`, named under the title.
        foot: a line of small print at the bottom (the time mapping).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12, 4.2))
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(MEASURES), sharex=True)
    colors = [f"C{i}" for i in range(10)]
    groups = list(bands.groupby(list(by), sort=False)) if len(bands) else []
    for i, (keys, g) in enumerate(groups):
        key: Hashable = keys[0] if len(by) == 1 and isinstance(keys, tuple) else keys
        color = colors[i % len(colors)]
        label = group_label(key, by, runs.get(key, int(g["runs"].max())))
        for ax, m in zip(axes, MEASURES, strict=True):
            ax.plot(g["t"], g[m], color=color, label=label, linewidth=1.6)
            if band != "none":
                ax.fill_between(
                    g["t"], g[f"{m}_lo"], g[f"{m}_hi"], color=color, alpha=0.18, linewidth=0
                )
    for ax, name in zip(axes, MEASURES.values(), strict=True):
        ax.set_title(name)
        ax.set_xlabel("t (source steps)")
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
    ncol = max(1, min(len(groups), 4))
    rows = math.ceil(len(groups) / ncol) if groups else 0
    fig.legend(
        *axes[0].get_legend_handles_labels(),
        loc="lower center",
        ncol=ncol,
        frameon=False,
        fontsize=9,
        bbox_to_anchor=(0.5, 0.035 if foot else 0.0),
        borderaxespad=0.2,
    )
    fig.suptitle(f"{title}\n{BANDS[band]}", fontsize=10)
    if foot:
        fig.text(0.5, 0.005, foot, ha="center", va="bottom", fontsize=7, color="0.3")
    # Fixed margins (inches over the figure's height) instead of tight_layout, which measures
    # every tick label and costs more than drawing the figure.
    height = fig.get_figheight()
    bottom = (0.55 + 0.27 * rows + (0.15 if foot else 0.0)) / height
    fig.subplots_adjust(left=0.04, right=0.99, top=1 - 0.85 / height, bottom=bottom, wspace=0.14)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    return path
