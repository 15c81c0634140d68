"""Flexibility over item ratio (F_r) and over distributions (F_ε), algorithms.md §7 and 10.

Z is the n_τ × n_r matrix of mean E_P over every run with τ_i(0) and r_j. For each column u,
I_u is the row (τ(0)) with the largest Z_iu (the maximum is over the τ index, algorithms.md §10),
and F_{r_u} = Σ_v |Z_{I_u u} − Z_{I_u v}| / Z_{I_u u}; F_r is the mean of F_{r_u}. F_ε is the same
with distributions for columns. Smaller is more flexible.

Decisions (documented, tested):
- r = 0 is skipped (E_P is 0/0 there) and a note says so; NaN E_P rows never enter a mean.
- A missing cell of Z (no runs with that τ(0) and column level) is NaN: it is skipped in the
  argmax and in the sum over v, and listed in the notes.
- Ties for the maximum: the first (smallest) τ(0) is taken, as numpy's argmax does.
- A column whose best mean is 0 (no τ(0) delivers a P item there) has an undefined F_u:
  it is NaN, left out of the mean F, and named in the notes.
- Over a single level F is undefined, not 0: the sum over v has only v = u, so F would read
  "perfectly flexible" for runs that were never asked to be flexible. It is NaN, and a
  report writes :data:`ONE_LEVEL`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

#: What a report writes for a flexibility over a single level (undefined, not 0).
ONE_LEVEL = "n/a (one level)"


@dataclass(frozen=True)
class Flexibility:
    """One variant's flexibility over one factor.

    Attributes:
        over: the column factor (``ratio`` or ``distribution``).
        value: F (the mean of the defined F_u), NaN if none is defined.
        per_level: F_u per column level.
        best_tau: I_u as a τ(0) value per column level.
        matrix: Z (rows τ(0), columns the levels), NaN where a cell is missing.
        notes: what was skipped and why.
    """

    over: str
    value: float
    per_level: pd.Series
    best_tau: pd.Series
    matrix: pd.DataFrame
    notes: tuple[str, ...]

    @property
    def one_level(self) -> bool:
        """Whether Z has a single column: F over one level is undefined."""
        return self.matrix.shape[1] == 1


def mean_matrix(
    df: pd.DataFrame,
    over: str,
    measure: str = "E_P",
    taus: Sequence | None = None,
    levels: Sequence | None = None,
) -> pd.DataFrame:
    """Z: mean ``measure`` per (τ(0), level), reindexed to the planned levels (NaN if absent)."""
    sub = df[df[measure].notna()]
    z = sub.groupby(["tau", over])[measure].mean().unstack(over)
    taus = sorted(df["tau"].unique()) if taus is None else list(taus)
    levels = sorted(df[over].unique()) if levels is None else list(levels)
    return z.reindex(index=taus, columns=levels).astype(float)


def flexibility_from_matrix(z: pd.DataFrame, over: str = "ratio") -> Flexibility:
    """F from a ready matrix Z (rows τ(0), columns the levels)."""
    notes = []
    values = z.to_numpy(dtype=float)
    per, best = {}, {}
    missing = [
        (t, c)
        for i, t in enumerate(z.index)
        for j, c in enumerate(z.columns)
        if np.isnan(values[i, j])
    ]
    for u, level in enumerate(z.columns):
        col = values[:, u]
        if np.isnan(col).all():
            per[level], best[level] = np.nan, np.nan
            notes.append(f"{over} = {level}: no runs at any τ(0); F_u undefined")
            continue
        i = int(np.nanargmax(col))
        best[level] = z.index[i]
        top = col[i]
        if top == 0:
            per[level] = np.nan
            notes.append(
                f"{over} = {level}: the best mean E_P is 0 (division by zero); F_u "
                "undefined and left out of F"
            )
            continue
        row = values[i]
        per[level] = float(np.nansum(np.abs(top - row)) / top)
    if missing:
        shown = ", ".join(f"(τ(0)={t}, {over}={c})" for t, c in missing[:10])
        more = f" and {len(missing) - 10} more" if len(missing) > 10 else ""
        notes.append(f"{len(missing)} missing cells of Z skipped: {shown}{more}")
    per_s = pd.Series(per, name=f"F_{over}_u", dtype=float)
    value = float(per_s.mean()) if per_s.notna().any() else float("nan")
    if z.shape[1] == 1:
        per_s[:] = float("nan")
        value = float("nan")
        notes.append(f"one level of {over} ({z.columns[0]}): F is undefined over a single level")
    return Flexibility(
        over=over,
        value=value,
        per_level=per_s,
        best_tau=pd.Series(best, name="best_tau", dtype=object),
        matrix=z,
        notes=tuple(notes),
    )


def flexibility(
    df: pd.DataFrame,
    over: str = "ratio",
    measure: str = "E_P",
    taus: Sequence | None = None,
    levels: Sequence | None = None,
) -> Flexibility:
    """F_r (``over="ratio"``) or F_ε (``over="distribution"``) of the runs of one variant.

    Args:
        df: the runs of one variant (tidy frame).
        over: the column factor.
        measure: E_P in the source.
        taus: planned τ(0) levels (default: those present); absent ones become missing rows.
        levels: planned column levels (default: those present).
    """
    notes = []
    if "ratio" in df.columns and (df["ratio"] == 0).any():
        df = df[df["ratio"] != 0]
        notes.append("r = 0 skipped: E_P is 0/0 when a world has no P item (algorithms.md §10)")
        if over == "ratio" and levels is not None:
            levels = [lv for lv in levels if lv != 0]
    if df.empty:
        nan = pd.Series(dtype=float)
        return Flexibility(over, float("nan"), nan, nan, pd.DataFrame(), tuple(notes))
    res = flexibility_from_matrix(mean_matrix(df, over, measure, taus, levels), over)
    return Flexibility(
        res.over, res.value, res.per_level, res.best_tau, res.matrix, tuple(notes) + res.notes
    )
