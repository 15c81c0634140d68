"""A/A designs: how often the report's rank test declares a win between an algorithm and itself.

Stopping on precision changes the sampling: a cell stops when its samples look tight, so
its runs are not the iid samples the rank test of a win assumes. This measures what that
does to table 7.1's test (:func:`epuck_swarm.analysis.wins.compare`, two-sided Mann-Whitney
at 0.05, then the one-sided tests) where no difference exists: each algorithm of the design
runs under ``--arms`` names (``honey_bee``, ``honey_bee~2``, ``honey_bee~3``: the same
controller registered again, so the runs of each name have their own seeds), one adaptive
design per algorithm, and every comparison between two names of one algorithm in a cell is
an A/A comparison. Any win or loss there is false. Its rate is printed for the design's own
target and for each looser one of ``--targets`` (a looser target's counts are a prefix of
the tighter one's, so the same runs serve), overall and by where the cells stopped (at
``min_runs``, between, at ``max_runs``), with a 95 % interval from resampling the cells;
and, as the contrast, what a count per configuration (each name stopped on its own runs)
would give on the same runs.

``--simulate N`` adds the same question on synthetic samples (normal, beta and binomial) at
half-widths that put most cells between ``min_runs`` and ``max_runs``, where the stopping
selects the most: N repetitions of a per-configuration count (each name stopped on its own
runs), of the per-cell count the sweep uses, and of fixed ``max_runs``. Its counts and tests
are checked against :func:`epuck_swarm.replicate.decide` and
:func:`~epuck_swarm.analysis.wins.compare` on the first repetitions.

    python -m epuck_swarm.analysis.replication_aa designs/replicate_aa.toml --out DIR --workers 2
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from epuck_swarm import registry
from epuck_swarm.design import Design, Run, load_design
from epuck_swarm.errors import ConfigError
from epuck_swarm.replicate import Replicate, decide, select
from epuck_swarm.sweep import design_rows, execute, run_sweep

from .frame import cell_keys, tidy
from .wins import compare, wins_losses

#: Between an algorithm's name and its copy's number.
TWIN = "~"
COLUMNS = ("config_id", "run_index", "E_P", "E_NP", "algorithm", "factor.*")


def names(base: str, arms: int) -> tuple[str, ...]:
    """The names one algorithm runs under: itself, then its copies."""
    return (base, *(f"{base}{TWIN}{k}" for k in range(2, arms + 1)))


def register_twins(all_names: tuple[str, ...]) -> list[str]:
    """Register every copy (``name~k``) as its algorithm's spec under the copy's name.

    Returns the names registered now (not those known before), for :func:`forget`.
    """
    added = []
    for name in all_names:
        base, sep, _ = name.partition(TWIN)
        if sep and name not in registry.names():
            registry.register(dataclasses.replace(registry.get(base), name=name))
            added.append(name)
    return added


def forget(added: list[str]) -> None:
    """Unregister the copies :func:`register_twins` added, so the catalogue is as before."""
    for name in added:
        registry.unregister(name)


@dataclasses.dataclass(frozen=True)
class Twinned:
    """The sweep's per-run function in a process that knows the copies (picklable)."""

    names: tuple[str, ...]

    def __call__(self, run: Run) -> dict[str, Any]:
        """Register the copies (once per process), then run as the sweep does."""
        register_twins(self.names)
        return execute(run)


def aa_designs(design: Design, arms: int) -> dict[str, Design]:
    """One design per algorithm of ``design``, the algorithm under ``arms`` names."""
    if design.replicate is None:
        raise ConfigError("design", "no [replicate]", "a design with a [replicate] table")
    if "algorithm" in design.same_seeds:
        raise ConfigError(
            "design: same_seeds",
            list(design.same_seeds),
            "no algorithm: the copies would run the same seeds, and never differ",
        )
    algorithms = dict(design.factors).get("algorithm", ("naive",))
    return {a: design.with_factor("algorithm", names(a, arms)) for a in algorithms}


def each_alone(rows: pd.DataFrame, rule: Replicate) -> pd.DataFrame:
    """The rows a count per configuration would keep: each name stopped on its own runs.

    Not the sweep's rule (that counts per cell); the contrast that shows why. Each such
    count is at most its cell's, so the cell's runs hold it.
    """
    keep = []
    for _, sub in rows.groupby("config_id"):
        count = decide([dict(zip(sub["run_index"], sub[rule.measure], strict=True))], rule)
        keep.append(sub[sub["run_index"] < count.runs])
    return pd.concat(keep, ignore_index=True) if keep else rows


def comparisons(
    design: Design, rows: pd.DataFrame, rule: Replicate, alone: bool = False
) -> pd.DataFrame:
    """Every A/A comparison of one algorithm's design under ``rule``, with its cell's count.

    With ``alone``, each configuration keeps the runs of its own count (:func:`each_alone`).
    """
    sel = select(dataclasses.replace(design, replicate=rule), rows)
    df = tidy(each_alone(sel.rows, rule) if alone else sel.rows)
    pairs = wins_losses(df).pairs
    if pairs.empty:
        return pairs
    keys = cell_keys(df)
    counts = tidy(sel.table).groupby(keys)["runs"].first().rename("count").reset_index()
    status = tidy(sel.table).groupby(keys)["status"].first().reset_index()
    out = pairs.merge(counts, on=keys).merge(status, on=keys)
    out["band"] = np.select(
        [out["count"] == rule.min_runs, out["status"] == "max_runs"],
        ["at min_runs", "at max_runs"],
        "between",
    )
    out.loc[out["status"] == "undecided", "band"] = "undecided"
    out["cell"] = out[keys].astype(str).agg("|".join, axis=1)
    return out


def rate(pairs: pd.DataFrame, seed: int = 0, resamples: int = 2000) -> dict[str, Any]:
    """The share of comparisons with a decision, and a 95 % interval resampling whole cells."""
    false = (pairs["outcome"] != 0).to_numpy()
    if not len(false):
        return {"comparisons": 0, "false_wins": 0, "rate": float("nan")}
    codes, _ = pd.factorize(pairs["cell"])
    per_cell = np.bincount(codes, weights=false), np.bincount(codes)
    rng = np.random.default_rng(seed)
    draws = rng.integers(0, len(per_cell[1]), size=(resamples, len(per_cell[1])))
    boot = per_cell[0][draws].sum(1) / per_cell[1][draws].sum(1)
    low, high = np.quantile(boot, [0.025, 0.975])
    return {
        "comparisons": int(len(false)),
        "false_wins": int(false.sum()),
        "rate": float(false.mean()),
        "ci95": [float(low), float(high)],
    }


def measure(designs: dict[str, Design], out: Path, targets: list[float]) -> dict[str, Any]:
    """The false-win rate per target, overall, per algorithm and per stopping band."""
    rule = next(iter(designs.values())).replicate
    assert rule is not None
    result: dict[str, Any] = {}
    for target in targets:
        key = "halfwidth" if rule.halfwidth is not None else "relative"
        looser = rule.looser(target)
        frames, alone = [], []
        for base, d in designs.items():
            rows, _ = design_rows(d, out / base, columns=list(COLUMNS))
            frames.append(comparisons(d, rows, looser).assign(algorithm=base))
            alone.append(comparisons(d, rows, looser, alone=True).assign(algorithm=base))
        pairs = pd.concat(frames, ignore_index=True)
        each = pd.concat(alone, ignore_index=True)
        entry = {
            "rule": looser.describe(),
            **rate(pairs),
            "mean_runs_per_configuration": float(pairs["count"].mean()) if len(pairs) else 0,
            "by_band": {b: rate(sub) for b, sub in pairs.groupby("band")},
            "by_algorithm": {a: rate(sub) for a, sub in pairs.groupby("algorithm")},
            "per_configuration": {
                **rate(each),
                "mean_runs_per_configuration": float((each["n_A"] + each["n_B"]).mean() / 2)
                if len(each)
                else 0,
                "by_band": {b: rate(sub) for b, sub in each.groupby("band")},
            },
        }
        result[f"{key}={target:g}"] = entry
    return result


# -- synthetic check --------------------------------------------------------------------------


def _counts(x: np.ndarray, rule: Replicate, h: float) -> np.ndarray:
    """Per-row count of one configuration's values under an absolute half-width ``h``."""
    from epuck_swarm.replicate import t_quantile

    reps = len(x)
    count = np.full(reps, rule.max_runs)
    open_ = np.ones(reps, bool)
    for n in range(rule.min_runs, rule.max_runs + 1):
        hw = t_quantile(rule.confidence, n - 1) * x[:, :n].std(1, ddof=1) / np.sqrt(n)
        hit = open_ & (hw <= h)
        count[hit] = n
        open_ &= ~hit
    return count


def _cell_counts(arms: list[np.ndarray], rule: Replicate, h: float) -> np.ndarray:
    from epuck_swarm.replicate import t_quantile

    reps = len(arms[0])
    count = np.full(reps, rule.max_runs)
    open_ = np.ones(reps, bool)
    for n in range(rule.min_runs, rule.max_runs + 1):
        q = t_quantile(rule.confidence, n - 1) / np.sqrt(n)
        hw = np.max([q * a[:, :n].std(1, ddof=1) for a in arms], axis=0)
        hit = open_ & (hw <= h)
        count[hit] = n
        open_ &= ~hit
    return count


def _outcomes(a: np.ndarray, b: np.ndarray, na: np.ndarray, nb: np.ndarray) -> np.ndarray:
    """:func:`compare` of a[i, :na[i]] with b[i, :nb[i]], grouped by sample sizes."""
    from scipy.stats import mannwhitneyu

    out = np.zeros(len(a), int)
    for x, y in set(zip(na.tolist(), nb.tolist(), strict=True)):
        m = (na == x) & (nb == y)
        two = mannwhitneyu(a[m, :x], b[m, :y], alternative="two-sided", axis=1).pvalue
        gt = mannwhitneyu(a[m, :x], b[m, :y], alternative="greater", axis=1).pvalue
        lt = mannwhitneyu(a[m, :x], b[m, :y], alternative="less", axis=1).pvalue
        out[m] = np.where(two < 0.05, np.where(gt < 0.05, 1, np.where(lt < 0.05, -1, 0)), 0)
    return out


DISTRIBUTIONS = {
    "normal": lambda rng, size: rng.normal(0.0, 1.0, size),
    "beta(8, 2)": lambda rng, size: rng.beta(8.0, 2.0, size),
    "binomial(20, 0.85) / 20": lambda rng, size: rng.binomial(20, 0.85, size) / 20,
}
#: Half-widths as a share of the population's standard deviation: most cells between
#: ``min_runs`` and ``max_runs`` (at 30 runs the t interval's half-width is 0.37 sigma).
RATIOS = (0.45, 0.6, 0.8)


def simulate(rule: Replicate, reps: int, seed: int, check: int = 200) -> list[dict[str, Any]]:
    """False decision rates of the three counts on synthetic A/A pairs (see the docstring)."""
    rng = np.random.default_rng(seed)
    rows = []
    for name, draw in DISTRIBUTIONS.items():
        sigma = float(draw(np.random.default_rng(seed + 1), 200_000).std())
        for ratio in RATIOS:
            h = ratio * sigma
            a = draw(rng, (reps, rule.max_runs))
            b = draw(rng, (reps, rule.max_runs))
            fixed = np.full(reps, rule.max_runs)
            own = (_counts(a, rule, h), _counts(b, rule, h))
            cell = _cell_counts([a, b], rule, h)
            abs_rule = dataclasses.replace(rule, halfwidth=h, relative=None)
            for i in range(min(check, reps)):  # the vectorised counts are the rule's
                cols = [dict(enumerate(a[i])), dict(enumerate(b[i]))]
                assert decide(cols[:1], abs_rule).runs == own[0][i], "per-configuration count"
                assert decide(cols, abs_rule).runs == cell[i], "per-cell count"
            row: dict[str, Any] = {"distribution": name, "halfwidth/sigma": ratio}
            for label, (na, nb) in {
                f"fixed {rule.max_runs}": (fixed, fixed),
                "per configuration": own,
                "per cell": (cell, cell),
            }.items():
                outcome = _outcomes(a, b, na, nb)
                for i in range(min(check, reps)):  # and the tests are the report's
                    assert outcome[i] == compare(a[i, : na[i]], b[i, : nb[i]]), "compare"
                row[label] = float((outcome != 0).mean())
                row[f"runs: {label}"] = float((na.mean() + nb.mean()) / 2)
            rows.append(row)
            print(json.dumps(row), file=sys.stderr, flush=True)
    return rows


def _pct(entry: dict[str, Any]) -> str:
    if not entry.get("comparisons"):
        return "-"
    low, high = entry["ci95"]
    return (
        f"{100 * entry['rate']:.1f} % ({entry['false_wins']} of {entry['comparisons']}; "
        f"{100 * low:.1f}-{100 * high:.1f})"
    )


def markdown(result: dict[str, Any]) -> str:
    """The false-win rates as Markdown tables."""
    bands = ("at min_runs", "between", "at max_runs")
    lines = [
        "| rule | runs per configuration | false wins, per cell (the sweep's count) | "
        + " | ".join(bands)
        + " | per configuration (contrast) |",
        "|---" * (4 + len(bands)) + "|",
    ]
    for entry in result["targets"].values():
        each = entry["per_configuration"]
        lines.append(
            f"| {entry['rule']} | {entry['mean_runs_per_configuration']:.1f} | {_pct(entry)} | "
            + " | ".join(_pct(entry["by_band"].get(b, {})) for b in bands)
            + f" | {_pct(each)}, {each['mean_runs_per_configuration']:.1f} runs |"
        )
    if result.get("simulated"):
        labels = [k for k in result["simulated"][0] if k not in ("distribution", "halfwidth/sigma")]
        rates = [k for k in labels if not k.startswith("runs: ")]
        lines += [
            "",
            "| distribution | half-width / σ | "
            + " | ".join(f"{k}: false wins (runs)" for k in rates)
            + " |",
            "|---" * (2 + len(rates)) + "|",
        ]
        for row in result["simulated"]:
            lines.append(
                f"| {row['distribution']} | {row['halfwidth/sigma']:g} | "
                + " | ".join(f"{100 * row[k]:.2f} % ({row['runs: ' + k]:.1f})" for k in rates)
                + " |"
            )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Sweep the A/A designs (resumable), measure, print and write the JSON."""
    p = argparse.ArgumentParser(
        prog="python -m epuck_swarm.analysis.replication_aa", description=__doc__
    )
    p.add_argument("design", type=Path, help="a design with [replicate]; its algorithms are copied")
    p.add_argument("--out", type=Path, required=True, help="the sweep directories (one each)")
    p.add_argument("--arms", type=int, default=3, help="names per algorithm (>= 2)")
    p.add_argument("--targets", default="", help="looser targets to measure too, e.g. 0.1")
    p.add_argument("--workers", type=int, default=None, help="local worker processes")
    p.add_argument("--no-sweep", action="store_true", help="measure what DIR holds only")
    p.add_argument("--simulate", type=int, default=0, metavar="N", help="synthetic repetitions")
    p.add_argument("--seed", type=int, default=46, help="seed of --simulate")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.add_argument("--json", action="store_true", help="print the JSON, not the tables")
    args = p.parse_args(argv)
    if args.arms < 2:
        p.error("--arms: an integer >= 2")
    added: list[str] = []
    try:
        design = load_design(args.design)
        designs = aa_designs(design, args.arms)
        every = tuple(n for d in designs.values() for n in dict(d.factors)["algorithm"])
        added = register_twins(every)
        rule = design.replicate
        assert rule is not None
        own = rule.bound
        targets = [own, *(float(t) for t in args.targets.split(",") if t.strip())]
        if any(t < own for t in targets):
            raise ConfigError("--targets", args.targets, f"targets >= the design's {own:g}")
        for base, d in designs.items():
            d.check()
            if not args.no_sweep:
                s = run_sweep(d, args.out / base, workers=args.workers, fn=Twinned(every))
                if not args.quiet:
                    print(f"{base}: {s.executed} runs now, {s.skipped} before", file=sys.stderr)
        result: dict[str, Any] = {"design": str(args.design), "arms": args.arms}
        result["targets"] = measure(designs, args.out, targets)
        if args.simulate:
            result["simulated"] = simulate(rule, args.simulate, args.seed)
    except ConfigError as e:
        print(f"replication_aa: error: {e}", file=sys.stderr)
        return 2
    finally:
        forget(added)  # the copies leave the catalogue as it was (a notebook, a test run)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "aa.json").write_text(json.dumps(result, indent=1))
    print(json.dumps(result, indent=1) if args.json else markdown(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
