"""Figures of the report (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import numpy.typing as npt  # noqa: E402
import pandas as pd  # noqa: E402

from .scalability import Scalability  # noqa: E402


def _save(fig, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def plot_time_series(series: pd.DataFrame, path: Path, title: str, by: str = "variant") -> Path:
    """τ(t), E_P^t and E_NP^t per variant (as thesis figs. 7.1-7.4), one panel per variant."""
    variants = list(dict.fromkeys(series[by]))
    fig, axes = plt.subplots(
        1,
        max(1, len(variants)),
        figsize=(4.2 * max(1, len(variants)), 3.4),
        sharey=True,
        squeeze=False,
    )
    for ax, v in zip(axes[0], variants, strict=False):
        s = series[series[by] == v]
        for col, style in (("tau", "-"), ("E_P", "--"), ("E_NP", ":")):
            if col in s.columns:
                ax.plot(s["t"], s[col], style, label={"tau": "τ(t)"}.get(col, col))
        ax.set_title(str(v))
        ax.set_xlabel("t (steps)")
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
    axes[0][0].legend(loc="best", fontsize=8)
    fig.suptitle(title, fontsize=9)
    return _save(fig, path)


def plot_scalability(results: dict[str, Scalability], path: Path, title: str) -> Path:
    """E_i / E_min per variant against the level, with the ideal or expected line."""
    fig, ax = plt.subplots(figsize=(5.2, 3.8))
    ref = None
    for v, res in results.items():
        t = res.table
        ax.plot(t[res.over], t["ratio"], "o-", label=str(v))
        ref = t
        over = res.over
    if ref is not None:
        label = "ideal (c_i / c_min)" if over == "swarm_density" else "expected (p_min / p_i)"
        ax.plot(ref[over], ref["reference"], "k--", label=label)
        ax.set_xlabel(
            {"swarm_density": "c (swarm density)", "density": "p (item density)"}.get(over, over)
        )
    ax.set_ylabel("E_i / E_min (mean E_P ratio)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title, fontsize=9)
    return _save(fig, path)


def plot_recruitment(
    table: pd.DataFrame, path: Path, title: str, column: str = "t_recruitment"
) -> Path:
    """Mean recruitment time share by distribution (groups) and r (bars)."""
    pivot = table.pivot_table(index="distribution", columns="ratio", values=column, aggfunc="mean")
    fig, ax = plt.subplots(figsize=(6, 3.8))
    n = max(1, len(pivot.columns))
    x = np.arange(len(pivot.index))
    width = 0.8 / n
    for k, r in enumerate(pivot.columns):
        ax.bar(x + k * width - 0.4 + width / 2, pivot[r], width, label=f"r = {r:g}")
    ax.set_xticks(x, [str(i) for i in pivot.index])
    ax.set_ylabel(f"{column} (share of steps)")
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=8)
    ax.set_title(title, fontsize=9)
    return _save(fig, path)


def plot_stuck_map(
    cells: npt.ArrayLike,
    counts: npt.ArrayLike,
    size: int,
    path: Path,
    title: str,
    items: np.ndarray | None = None,
) -> Path:
    """Where robots were stuck: stuck robot-steps per cell as a heat map (log colour scale).

    Args:
        cells: flat cell indices ``x * size + y`` (the ``stuck_cells`` column).
        counts: stuck robot-steps in each of those cells (``stuck_counts``), summed over runs.
        size: Lambda.
        path: the PNG to write.
        title: the figure title.
        items: the ``(size, size)`` item lattice at the start, drawn faintly underneath.
    """
    from matplotlib.colors import LogNorm

    flat = np.zeros(size * size)
    np.add.at(flat, np.asarray(cells, dtype=np.int64), np.asarray(counts, dtype=float))
    grid = flat.reshape(size, size)
    fig, ax = plt.subplots(figsize=(6.4, 5.6))
    if items is not None:
        ax.imshow(
            np.where(items.T > 0, 1.0, np.nan),
            origin="lower",
            cmap="Greys",
            vmin=0,
            vmax=4,
            extent=(0, size, 0, size),
            interpolation="nearest",
        )
    shown = np.where(grid.T > 0, grid.T, np.nan)
    vmax = max(float(np.nanmax(shown)) if np.isfinite(shown).any() else 1.0, 1.0)
    im = ax.imshow(
        shown,
        origin="lower",
        cmap="inferno_r",
        norm=LogNorm(vmin=1, vmax=vmax),
        extent=(0, size, 0, size),
        interpolation="nearest",
    )
    fig.colorbar(im, ax=ax, label="stuck robot-steps per cell")
    ax.set_xlabel("x (cells)")
    ax.set_ylabel("y (cells)")
    ax.set_title(title, fontsize=9)
    return _save(fig, path)


def plot_backend_scatter(
    configs: pd.DataFrame, path: Path, title: str, by: str = "variant"
) -> Path:
    """Continuous against grid mean E_P per configuration, coloured by algorithm.

    The diagonal is agreement; each point's bars span the two backends' standard errors
    where the frame has them (``se:<backend>``).
    """
    fig, ax = plt.subplots(figsize=(4.8, 4.6))
    for v, s in configs.groupby(by, sort=True):
        ax.errorbar(
            s["E_P:grid"],
            s["E_P:continuous"],
            xerr=s.get("se:grid"),
            yerr=s.get("se:continuous"),
            fmt="o",
            ms=4,
            alpha=0.8,
            capsize=0,
            elinewidth=0.6,
            label=str(v),
        )
    ax.plot([0, 1], [0, 1], "k--", lw=0.8, label="agreement")
    ax.set_xlim(-0.02, 1.02)
    ax.set_ylim(-0.02, 1.02)
    ax.set_aspect("equal")
    ax.set_xlabel("E_P, grid (mean per configuration)")
    ax.set_ylabel("E_P, continuous (mean per configuration)")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(title, fontsize=9)
    return _save(fig, path)
