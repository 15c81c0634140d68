"""The sweep report: every algorithms.md §7 measure as Markdown tables, CSV files and PNG figures.

Input is result rows (and optionally the planned configurations); output is a folder with
``report.md``, one CSV per table and the figures. Missing cells of the design are listed and
skipped by each measure (the measure modules say how); they never stop the report.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from pathlib import Path

import pandas as pd
from scipy.stats import wilcoxon

from epuck_swarm.replicate import Selection

from . import plots
from .behaviour import CORE_SERIES, budget_table, mean_series
from .crossval import BACKENDS, cross_validation
from .efficiency import efficiency_table
from .flexibility import ONE_LEVEL, flexibility
from .frame import FACTORS, cell_keys, describe_levels, missing_cells, planned_cells, tidy
from .robustness import FAULT_LEVELS, fault_factors, plot_robustness, robustness_table
from .scalability import REFERENCE, choose_size, scalability
from .wins import losses_by_factor, wins_losses

#: Where the report's section numbers point: every heading cites the section of the
#: algorithm reference that defines its measure.
REFERENCE_NOTE = (
    "Section numbers (algorithms.md §N) refer to docs/algorithms.md, epuck-swarm's algorithm "
    "reference: the algorithms, the measures and their formulas, and the resolutions of the "
    "source's gaps."
)

#: Named cells of algorithms.md §8 drawn on their own when the results hold them.
SCENARIOS = {
    "scenario A (thesis fig. 7.1)": {"distribution": "uniform", "ratio": 0.75, "tau": 0.0},
    "scenario B (thesis figs. 7.2-7.4)": {
        "distribution": "gaussian",
        "ratio": 0.2,
        "density": 0.9,
        "size": 100,
        "tau": 0.8,
        "swarm_density": 0.5,
    },
}


def _fmt(v) -> str:
    if isinstance(v, float):
        return "" if math.isnan(v) else f"{v:.4g}"
    return str(v)


def md_table(df: pd.DataFrame, max_rows: int = 40) -> str:
    """A GitHub Markdown table (the first ``max_rows`` rows, then a count of the rest)."""
    if df is None or df.empty:
        return "_(empty)_\n"
    cols = list(df.columns)
    lines = ["| " + " | ".join(map(str, cols)) + " |", "|" + "---|" * len(cols)]
    for _, row in df.head(max_rows).iterrows():
        lines.append("| " + " | ".join(_fmt(row[c]) for c in cols) + " |")
    if len(df) > max_rows:
        lines.append(f"\n_{len(df) - max_rows} more rows in the CSV._")
    return "\n".join(lines) + "\n"


class _Writer:
    """Collects the Markdown and writes tables and figures beside it."""

    def __init__(self, out: Path):
        self.out = Path(out)
        self.out.mkdir(parents=True, exist_ok=True)
        self.md: list[str] = []

    def text(self, *lines: str) -> None:
        self.md.extend(lines)
        self.md.append("")

    def table(self, df: pd.DataFrame, name: str, caption: str = "") -> None:
        df.to_csv(self.out / f"{name}.csv", index=False)
        if caption:
            self.md.append(caption + "\n")
        self.md.append(md_table(df))
        self.md.append(f"CSV: [{name}.csv]({name}.csv)\n")

    def notes(self, notes: Sequence[str]) -> None:
        for n in dict.fromkeys(notes):
            self.md.append(f"- note: {n}")
        if notes:
            self.md.append("")

    def figure(self, path: Path, caption: str) -> None:
        self.md.append(f"![{caption}]({Path(path).name})\n")
        self.md.append(f"_{caption}_\n")


def build_report(
    rows: pd.DataFrame,
    out: Path,
    *,
    errors: pd.DataFrame | None = None,
    planned: Sequence[str] | None = None,
    runs: int | None = None,
    title: str = "Sweep report",
    header: Sequence[str] = (),
    replication: Selection | None = None,
) -> Path:
    """Write ``out/report.md`` with its CSVs and PNGs; returns the Markdown path.

    Args:
        rows: result rows (``read_results``).
        out: the report folder.
        errors: error rows of the sweep (runs that raised).
        planned: the canonical JSON of every planned configuration (for missing cells).
        runs: runs planned per configuration.
        title: the report's heading.
        header: lines describing the design, printed under the heading.
        replication: an adaptive design's selection (:func:`epuck_swarm.replicate.select`):
            ``rows`` are then its rows, and the report lists each configuration's runs and
            achieved half-width.
    """
    w = _Writer(out)
    w.text(f"# {title}", *header)
    w.text(REFERENCE_NOTE)
    series = tidy(rows) if len(rows) else rows
    # Every measure but behaviour groups scalars only: without the time series, each of the
    # many group-bys copies a few numeric columns, not a million lists.
    df = series[[c for c in series.columns if not str(c).startswith("series.")]]
    _coverage(w, df, errors, planned, None if replication else runs)
    if replication is not None:
        _replication(w, replication)
    if df.empty or "E_P" not in df.columns:
        w.text("No finished runs: nothing to analyse yet.")
        return _finish(w)
    w.text(
        "## Efficiency (algorithms.md §7)",
        f"Mean E_P and E_NP over every finished run. Covers: {describe_levels(df)}.",
    )
    w.table(efficiency_table(df), "efficiency", "Per algorithm:")
    eff_cells = efficiency_table(df, by=[*cell_keys(df), "variant"])
    eff_cells.to_csv(w.out / "efficiency_by_configuration.csv", index=False)
    w.text("Per configuration: [efficiency_by_configuration.csv](efficiency_by_configuration.csv).")
    _wins(w, df)
    _flexibility(w, df)
    _cross_validation(w, df)
    _scalability(w, df)
    _robustness(w, df)
    _branches(w, df)
    _behaviour(w, series, df)
    return _finish(w)


def _robustness(w, df) -> None:
    levels = fault_factors(df)
    if not levels:
        return
    w.text(
        "## Robustness: E_P against fault level (algorithms.md §9)",
        "Mean E_P (± one standard deviation) per algorithm at each level of each fault "
        "factor, all other factors pooled; `E_P_rel` is the mean over the same algorithm's "
        "mean at the lowest level. Destroyed robots stay in the arena as obstacles; faulty "
        "scouts measure μ = 1 at every site (honey bee only).",
    )
    for level in levels:
        table = robustness_table(df, level)
        slug = level.split(".")[-1]
        w.table(
            table,
            f"robustness_{slug}",
            f"{FAULT_LEVELS[level]} (`{level}`). Covers: {describe_levels(df)}.",
        )
        png = plot_robustness(
            table, level, w.out / f"robustness_{slug}.png", f"E_P against {FAULT_LEVELS[level]}"
        )
        w.figure(png, f"Mean E_P against {FAULT_LEVELS[level]}, per algorithm.")


def branch_table(df: pd.DataFrame, level: str) -> pd.DataFrame:
    """E_P per checkpoint (rows) and fault level (columns), paired on each checkpoint's state.

    The last rows are the mean over checkpoints, the mean paired difference from the lowest
    level, and the two-sided Wilcoxon signed-rank p of that difference over the checkpoints.
    """
    table = df.pivot_table(index="from", columns=level, values="E_P", aggfunc="mean")
    table.index = ["/".join(Path(str(p)).parts[-2:]) for p in table.index]
    base = table.columns[0]
    diff = table.sub(table[base], axis=0)
    p_values = {}
    for c in table.columns:
        d = diff[c].dropna()
        p_values[c] = float(wilcoxon(d).pvalue) if len(d) >= 2 and (d != 0).any() else float("nan")
    extra = pd.DataFrame(
        [table.mean(), diff.mean(), pd.Series(p_values)],
        index=["mean", f"paired difference from {base}", "signed-rank p"],
    )
    return pd.concat([table, extra]).reset_index(names="checkpoint")


def _branches(w, df) -> None:
    if "from" not in df.columns:
        return
    levels = fault_factors(df)
    w.text(
        "## Branches from checkpoints",
        "Every configuration ran from each checkpoint of the design's `from`: the levels of "
        "a fault factor share one swarm state at the checkpoint's step, so they are compared "
        "checkpoint by checkpoint (E_P at the end).",
    )
    for level in levels:
        w.table(
            branch_table(df, level),
            f"branches_{level.split('.')[-1]}",
            f"{FAULT_LEVELS.get(level, level)} (`{level}`):",
        )


def _finish(w: _Writer) -> Path:
    path = w.out / "report.md"
    path.write_text("\n".join(w.md) + "\n", encoding="utf-8")
    return path


def _coverage(w, df, errors, planned, runs) -> None:
    w.text("## Coverage")
    n_err = 0 if errors is None or errors.empty else len(errors)
    lines = [f"- finished runs: {len(df)}", f"- failed runs (recorded errors): {n_err}"]
    if planned is not None and runs is not None:
        lines.insert(
            0,
            f"- planned: {len(planned)} configurations × {runs} runs = {len(planned) * runs} runs",
        )
        miss = missing_cells(planned_cells(planned), df, runs)
        absent = int((miss["runs_done"] == 0).sum()) if len(miss) else 0
        lines.append(
            f"- configurations short of runs: {len(miss)} ({absent} with none); "
            "each measure below skips them and says so"
        )
        miss.to_csv(w.out / "missing_configurations.csv", index=False)
        lines.append("- list: [missing_configurations.csv](missing_configurations.csv)")
    w.text(*lines)
    if n_err:
        cols = [c for c in ("run_id", "design_config", "error", "worker") if c in errors]
        w.table(errors[cols], "errors", "Runs that raised (first lines of their errors):")


def _replication(w, sel: Selection) -> None:
    """Per configuration: the runs its cell's count gave it and the half-width it reached."""
    t = sel.table
    w.text(
        "## Adaptive replication",
        "Each design cell (a configuration's algorithms together) ran until every one of "
        "them met the target, or to the most runs; every measure below uses exactly those "
        "runs.",
    )
    if t.empty:
        return
    by = t["status"].value_counts()
    lines = [
        f"- cells: {sel.cells}; configurations: {len(t)}; runs used: {int(t['runs'].sum())} "
        f"of at most {len(t) * sel.rule.max_runs} ({len(t)} × {sel.rule.max_runs}, "
        "the fixed design of the most runs)",
        f"- configurations whose cell met the target: {int(by.get('met', 0))}; stopped at the "
        f"most runs: {int(by.get('max_runs', 0))}; undecided: {int(by.get('undecided', 0))}",
        f"- runs per configuration: median {t['runs'].median():g}, "
        f"{int(t['runs'].min())} to {int(t['runs'].max())}",
    ]
    if sel.surplus:
        lines.append(
            f"- {sel.surplus} finished runs beyond their cell's count (swept by another design "
            "into this directory) are surplus: left out of every table"
        )
    w.text(*lines)
    keep = [c for c in t.columns if c not in ("config_id",) and t[c].nunique(dropna=False) > 1]
    shown = t[[*dict.fromkeys(["algorithm", *keep])]]
    for c in ("runs", "mean", "halfwidth", "target", "status"):
        if c not in shown.columns:
            shown = shown.assign(**{c: t[c]})
    w.table(
        shown,
        "replication",
        "Per configuration: runs used, the mean and the achieved half-width of the interval "
        "(`target`: the widest allowed):",
    )


def _wins(w, df) -> None:
    w.text(
        "## Pairwise wins and losses (algorithms.md §7, thesis table 7.1)",
        "Per configuration and pair: two-sided Mann-Whitney U at 0.05, then the one-sided "
        f"tests decide. Covers: {describe_levels(df)}.",
    )
    res = wins_losses(df)
    pooled = "backend" in df.columns and df["backend"].nunique() > 1
    w.table(
        res.table,
        "wins_losses",
        "Share of each algorithm's comparisons"
        + (
            " (each comparison within one backend, the counts of both pooled; per "
            "backend below, under Cross-validation):"
            if pooled
            else ":"
        ),
    )
    if len(res.pairs):
        res.pairs.to_csv(w.out / "comparisons.csv", index=False)
        w.text("Every comparison: [comparisons.csv](comparisons.csv).")
        varying = [k for k in cell_keys(df) if k in res.pairs and res.pairs[k].nunique() > 1]
        by_factor = losses_by_factor(res.pairs, varying)
        if len(by_factor) and by_factor["losses"].any():
            by_factor.to_csv(w.out / "losses_by_factor.csv", index=False)
            w.text(
                "Where each algorithm loses, at every level of every factor that varies, and "
                "to which rival: [losses_by_factor.csv](losses_by_factor.csv)."
            )
            for variant, sub in by_factor[by_factor["losses"] > 0].groupby("variant"):
                w.table(
                    sub.drop(columns="variant"),
                    "losses_" + re.sub(r"[^A-Za-z0-9_]+", "_", str(variant)).strip("_"),
                    f"{variant}: its losses by factor level (levels with a loss):",
                )
    w.notes(res.notes)


def _cross_validation(w, df) -> None:
    """Grid against continuous, when the rows hold both (``compare DESIGN``)."""
    if "backend" not in df.columns or not set(BACKENDS) <= set(df["backend"]):
        return
    cv = cross_validation(df)
    s = cv.summary
    w.text(
        "## Cross-validation: grid against continuous (docs/cross-validation.md)",
        "Each configuration on both backends; with `compare DESIGN` the seeds are the "
        "same, so run i is the same world and swarm on both bodies. Per configuration: "
        "the two-sided rank-sum test between the backends' E_P samples and Cliff's delta "
        "of continuous against grid (−1: every continuous run below every grid run).",
        *(f"- time mapping: {t}" for t in s["time_mapping"].values()),
        f"- Spearman rank correlation of the configurations' mean E_P: "
        f"{_fmt(s['spearman_E_P']) or 'undefined (fewer than 3 configurations)'}",
        f"- the algorithm order (sign of the mean E_P difference of each pair, per "
        f"configuration) agrees in {_fmt(100 * s['order_agreement'])} % of "
        f"{s['order_cases']} cases",
        f"- configurations whose backends differ at p < 0.05: {s['differing']} of "
        f"{s['configurations']}",
    )
    png = plots.plot_backend_scatter(
        cv.configurations, w.out / "backends_scatter.png", "mean E_P per configuration"
    )
    w.figure(
        png,
        "Continuous against grid mean E_P per configuration (bars: standard "
        "errors), coloured by algorithm; the dashed line is agreement.",
    )
    wins = pd.concat([t.assign(backend=b) for b, t in cv.wins.items()], ignore_index=True)
    w.table(
        wins[["backend", *[c for c in wins.columns if c != "backend"]]],
        "wins_losses_by_backend",
        "Table 7.1's wins and losses on each backend:",
    )
    flex = pd.concat([t.assign(backend=b) for b, t in cv.flexibility.items()], ignore_index=True)
    if len(flex.columns) > 2:
        w.table(
            flex[["backend", *[c for c in flex.columns if c != "backend"]]],
            "flexibility_by_backend",
            "F_ε and F_r on each backend:",
        )
    cols = [*cv.varying, "E_P:grid", "E_P:continuous", "p_value", "effect"]
    w.table(
        cv.disagreeing()[cols],
        "disagreeing_configurations",
        "The configurations whose backends differ (p < 0.05), largest effect first:",
    )
    cv.configurations.to_csv(w.out / "backends_by_configuration.csv", index=False)
    cv.pairs.to_csv(w.out / "backends_order.csv", index=False)
    w.text(
        "Every configuration: [backends_by_configuration.csv]"
        "(backends_by_configuration.csv); every algorithm pair: "
        "[backends_order.csv](backends_order.csv)."
    )


def _flexibility(w, df) -> None:
    w.text(
        "## Flexibility F_r and F_ε (algorithms.md §7, thesis table 7.2)",
        "Z_ij = mean E_P over every run with τ_i(0) and level j; the best τ(0) per level "
        "(max over the τ index, algorithms.md §10). Smaller is more flexible.",
    )
    summary, levels, matrix, notes = [], [], [], []
    # Two bodies are two experiments: their runs are never pooled into one matrix.
    by = (
        ["backend", "variant"]
        if "backend" in df.columns and df["backend"].nunique() > 1
        else ["variant"]
    )
    for key, sub in df.groupby(by, sort=True):
        row = dict(zip(by, key if isinstance(key, tuple) else (key,), strict=True))
        v = " on ".join(str(row[k]) for k in reversed(by))
        for over, name in (("ratio", "F_r"), ("distribution", "F_ε")):
            if over not in sub.columns:
                continue
            res = flexibility(
                sub, over, taus=sorted(df["tau"].unique()), levels=sorted(df[over].unique())
            )
            row[name] = ONE_LEVEL if res.one_level else res.value
            notes += [f"{v}, {name}: {n}" for n in res.notes]
            for lv, f in res.per_level.items():
                levels.append(
                    {
                        "variant": v,
                        "measure": name,
                        "level": lv,
                        "F_u": ONE_LEVEL if res.one_level else f,
                        "best_tau": res.best_tau.get(lv),
                    }
                )
            for tau, r in res.matrix.iterrows():
                for lv, z in r.items():
                    matrix.append(
                        {"variant": v, "over": over, "tau": tau, "level": lv, "mean_E_P": z}
                    )
        summary.append(row)
    w.table(pd.DataFrame(summary), "flexibility", f"Covers: {describe_levels(df)}.")
    w.table(pd.DataFrame(levels), "flexibility_levels", "F_u per level and its best τ(0):")
    pd.DataFrame(matrix).to_csv(w.out / "flexibility_matrices.csv", index=False)
    w.text("The matrices Z and D: [flexibility_matrices.csv](flexibility_matrices.csv).")
    w.notes(notes)


def _scalability(w, df) -> None:
    size, size_notes = choose_size(df)
    for over, name, fig_title in (
        ("swarm_density", "S_c", "swarm scalability"),
        ("density", "S_p", "problem scalability"),
    ):
        w.text(
            f"## {fig_title.capitalize()} {name} (algorithms.md §7)",
            f"At Λ = {size}. Two values, labelled: `S_i` is the formula (E_i − E_min)/E_min "
            f"and {name} = Σ S_i; `ratio` is E_i/E_min, which thesis tables 7.3/7.4 show "
            f"(1 at the smallest level). Reference: {REFERENCE[over]}.",
        )
        w.notes(size_notes)
        results, rows, totals, notes = {}, [], [], []
        sub_all = df[df["size"] == size]
        for v, sub in df.groupby("variant", sort=True):
            res = scalability(sub, over, size=size, levels=sorted(sub_all[over].unique()))
            results[v] = res
            totals.append(
                {
                    "variant": v,
                    f"{name} (formula Σ S_i)": res.value,
                    "ratio at largest level (E_max/E_min)": res.table["ratio"].iloc[-1],
                }
            )
            rows += [{"variant": v, **r} for r in res.table.to_dict("records")]
            notes += [f"{v}: {n}" for n in res.notes]
        key = "swarm" if over == "swarm_density" else "problem"
        w.table(pd.DataFrame(totals), f"scalability_{key}_summary")
        w.table(pd.DataFrame(rows), f"scalability_{key}", "Per level:")
        w.notes(notes)
        cover = describe_levels(sub_all)
        png = plots.plot_scalability(
            results, w.out / f"scalability_{key}.png", f"{fig_title}, Λ = {size}"
        )
        w.figure(
            png,
            f"{fig_title.capitalize()}: E_i/E_min per algorithm with the "
            f"{REFERENCE[over].split(' ')[0]} line. Covers: {cover}.",
        )


def _behaviour(w, df, flat) -> None:
    w.text(
        "## Behaviour over time (algorithms.md §7)",
        "τ(t), E_P^t and E_NP^t averaged over runs at each sample time.",
    )
    if "series.t" not in df.columns:
        w.text("No time series in these results.")
        return
    series = mean_series(df, by=("variant",))
    w.table(series, "behaviour_series", "All configurations pooled, per algorithm:")
    png = plots.plot_time_series(series, w.out / "behaviour_all.png", "all configurations")
    w.figure(
        png,
        "τ(t), E_P and E_NP over time, all configurations pooled. "
        f"Covers: {describe_levels(flat)}.",
    )
    for name, cell in SCENARIOS.items():
        mask = pd.Series(True, index=flat.index)
        for k, v in cell.items():
            mask &= (flat[k] == v) if k in flat.columns else False
        sub = df[mask] if mask.any() else flat[mask]
        if sub.empty:
            w.text(f"{name}: not in these results.")
            continue
        s = mean_series(sub, by=("variant",), columns=list(CORE_SERIES))
        slug = name.split(" (")[0].replace(" ", "_")
        png = plots.plot_time_series(s, w.out / f"behaviour_{slug}.png", name)
        s.to_csv(w.out / f"behaviour_{slug}.csv", index=False)
        w.figure(png, f"{name}. Covers: {describe_levels(flat[mask])}.")
    w.text("### Time budgets: waiting and recruitment (honey bee)")
    budgets = budget_table(df, by=("variant", "distribution", "ratio"))
    if budgets.empty:
        w.text(
            "No t_wait / t_recruitment series in these results (they are recorded for the "
            "honey bee only)."
        )
        return
    w.table(
        budgets,
        "time_budgets",
        "Mean share of steps spent waiting and recruiting "
        "(last sample of the cumulative series), and per item delivered:",
    )
    if "t_recruitment" in budgets.columns:
        for v, sub in budgets.groupby("variant"):
            if sub["t_recruitment"].notna().any():
                variant = str(v)  # a variant's name
                slug = "".join(ch if ch.isalnum() else "_" for ch in variant)
                png = plots.plot_recruitment(
                    sub, w.out / f"recruitment_{slug}.png", f"recruitment time, {variant}"
                )
                cover = describe_levels(flat[flat["variant"] == v], keys=FACTORS)
                w.figure(
                    png,
                    f"Recruitment time share of {variant} by distribution and r. Covers: {cover}.",
                )
