"""What adaptive replication saves: an adaptive design against the same cells run max_runs times.

The adaptive design (with ``[replicate]``) is swept into DIR, then the fixed design (the same
factors and seed, every configuration run ``max_runs`` times) into the same DIR: run i of a
configuration is the same run in both, so the fixed sweep runs only what the adaptive one did
not, and the adaptive design's rows are a subset of the fixed design's. Both sweeps resume.
Then, from DIR's rows:

- runs and core-hours of each: the sum of the runs' ``cpu_seconds`` (the CPU time of the
  process that ran each; a run recorded without it, by an older version, counts the mean of
  its configuration's runs that have it);
- the wins and losses of table 7.1 on each, and how many of the per-cell decisions (win,
  loss or none for each pair of algorithms in each cell) are the same.

    python -m epuck_swarm.analysis.replication_savings designs/replicate.toml --out DIR
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from epuck_swarm.design import Design, load_design
from epuck_swarm.errors import ConfigError
from epuck_swarm.replicate import Replicate, select
from epuck_swarm.sweep import design_rows, run_sweep

from .frame import cell_keys, tidy
from .wins import wins_losses

#: What the comparison reads of each row.
COLUMNS = ("config_id", "run_index", "E_P", "E_NP", "cpu_seconds", "algorithm", "factor.*")


def core_seconds(rows: pd.DataFrame) -> pd.Series:
    """Each row's CPU seconds; a row without them gets its configuration's mean."""
    cpu = rows["cpu_seconds"] if "cpu_seconds" in rows else pd.Series(float("nan"), rows.index)
    return cpu.fillna(cpu.groupby(rows["config_id"]).transform("mean"))


def fixed_of(design: Design) -> Design:
    """The design with every configuration run ``max_runs`` times (no ``[replicate]``)."""
    assert design.replicate is not None
    return dataclasses.replace(design, replicate=None, runs=design.replicate.max_runs)


def sweep_both(design: Design, out: Path, workers: int | None, quiet: bool) -> None:
    """The adaptive design, then the fixed one, into ``out`` (each resumes)."""
    for name, d in (("adaptive", design), ("fixed", fixed_of(design))):
        with Bar(name, quiet) as bar:
            run_sweep(
                d, out, workers=workers, on_start=bar.start, on_plan=bar.plan, on_result=bar.land
            )


class Bar:
    """A progress bar for :func:`run_sweep`'s callbacks (none when quiet)."""

    def __init__(self, name: str, quiet: bool) -> None:
        self.name, self.quiet = name, quiet
        self.bar: Any = None

    def __enter__(self) -> Bar:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.bar is not None:
            self.bar.close()

    def start(self, planned: int, skipped: int) -> None:
        """The sweep's plan: its runs (at most) and those already finished."""
        if not self.quiet:
            from tqdm import tqdm

            self.bar = tqdm(
                total=planned, initial=skipped, desc=self.name, unit="run", file=sys.stderr
            )

    def plan(self, planned: int) -> None:
        """An adaptive sweep's lowered bound."""
        if self.bar is not None:
            self.bar.total = planned
            self.bar.refresh()

    def land(self, run: Any, row: dict[str, Any]) -> None:
        """One row recorded."""
        if self.bar is not None:
            self.bar.update(1)


def decisions(df: pd.DataFrame) -> pd.DataFrame:
    """Every (cell, A, B) comparison of table 7.1 with its outcome for A (+1, -1, 0)."""
    pairs = wins_losses(df).pairs
    return pairs[[*cell_keys(df), "A", "B", "outcome", "n_A", "n_B"]]


def fixed_rows(design: Design, out: Path) -> pd.DataFrame:
    """The fixed design's rows in ``out`` (all of them, or a one-line error)."""
    fixed = fixed_of(design)
    rows, _ = design_rows(fixed, out, columns=list(COLUMNS))
    per_config = rows.groupby("config_id").size() if len(rows) else pd.Series(dtype=int)
    n_configs = len(fixed.configurations())
    if len(per_config) < n_configs or (per_config < fixed.runs).any():
        raise ConfigError(
            "DIR",
            str(out),
            f"a directory holding the fixed design's {n_configs} x {fixed.runs} runs "
            f"(it has {len(rows)}): run without --no-sweep to finish them",
        )
    return rows.assign(cpu_measured=rows.get("cpu_seconds"), cpu_seconds=core_seconds(rows))


def summary(df: pd.DataFrame) -> dict[str, Any]:
    """Runs, core-hours and table 7.1 of one set of rows."""
    res = wins_losses(df)
    return {
        "runs": len(df),
        "core_hours": float(df["cpu_seconds"].sum()) / 3600,
        "timed_runs": int(df["cpu_measured"].notna().sum()),
        "table_7_1": res.table[["variant", "comparisons", "wins_pct", "losses_pct"]].to_dict(
            "records"
        ),
    }


def compare(design: Design, out: Path, extra: Sequence[Replicate] = ()) -> dict[str, Any]:
    """The savings and the agreement of the decisions, from ``out``'s rows.

    Args:
        design: the adaptive design.
        out: a directory holding its fixed design's runs.
        extra: other rules measured on the same rows (a rule's runs are the first n of
            each configuration, so every rule up to ``max_runs`` is in them).
    """
    rows = fixed_rows(design, out)
    fixed = tidy(rows)
    result: dict[str, Any] = {"fixed": summary(fixed), "rules": []}
    f = decisions(fixed)
    keys = [*cell_keys(fixed), "A", "B"]
    assert design.replicate is not None
    for rule in (design.replicate, *extra):
        sel = select(dataclasses.replace(design, replicate=rule), rows)
        df = tidy(sel.rows)
        entry = {"rule": rule.describe(), **summary(df)}
        both = f.merge(decisions(df), on=keys, suffixes=("_fixed", "_adaptive"), how="left")
        same: pd.Series = both["outcome_fixed"] == both["outcome_adaptive"]
        confusion = pd.crosstab(both["outcome_fixed"], both["outcome_adaptive"]).to_dict()
        entry["agreement"] = {
            "decisions": len(both),
            "same": int(same.sum()),
            "share": float(same.mean()) if len(both) else float("nan"),
            "by_outcome": {
                f"fixed {k_f:+d} -> adaptive {k_a:+d}": int(v)
                for k_a, col in confusion.items()
                for k_f, v in col.items()
                if v
            },
            "differing": both[~same][
                [*keys, "outcome_fixed", "outcome_adaptive", "n_A_adaptive"]
            ].to_dict("records"),
        }
        entry["runs_share"] = entry["runs"] / result["fixed"]["runs"]
        total = result["fixed"]["core_hours"]
        entry["core_hours_share"] = entry["core_hours"] / total if total else math.nan
        t = sel.table
        entry["counts"] = {
            "cells": sel.cells,
            "per_configuration_mean": float(t["runs"].mean()),
            "cells_at_min_runs": sum(c.runs == rule.min_runs for c in sel.counts),
            "cells_at_max_runs": sum(c.decided and not c.met for c in sel.counts),
        }
        result["rules"].append(entry)
    return result


def parse_targets(text: str, rule: Replicate) -> list[Replicate]:
    """``halfwidth=0.02,relative=0.1``: the design's rule with each of these targets."""
    out = []
    for item in (t.strip() for t in text.split(",") if t.strip()):
        kind, _, value = item.partition("=")
        try:
            number = float(value)
        except ValueError:
            number = math.nan
        if kind not in ("halfwidth", "relative") or not number > 0:
            raise ConfigError("--targets", item, "halfwidth=X or relative=X with X > 0")
        out.append(
            dataclasses.replace(
                rule,
                halfwidth=number if kind == "halfwidth" else None,
                relative=number if kind == "relative" else None,
            )
        )
    return out


def markdown(result: dict[str, Any]) -> str:
    """The savings table as Markdown: one row per rule, and table 7.1 beside the fixed one."""
    f = result["fixed"]
    variants = [r["variant"] for r in f["table_7_1"]]
    lines = [
        f"Fixed: {f['runs']} runs, {f['core_hours']:.3f} core-hours.",
        "",
        "| rule | runs | of fixed | core-hours | of fixed | decisions the same | "
        + " | ".join(f"{v} wins / losses %" for v in variants)
        + " |",
        "|---" * (6 + len(variants)) + "|",
    ]

    def wl(table: list[dict[str, Any]]) -> list[str]:
        by = {r["variant"]: r for r in table}
        return [f"{by[v]['wins_pct']:.1f} / {by[v]['losses_pct']:.1f}" for v in variants]

    lines.append(
        f"| fixed | {f['runs']} | 100 % | {f['core_hours']:.3f} | 100 % | | "
        + " | ".join(wl(f["table_7_1"]))
        + " |"
    )
    for r in result["rules"]:
        a = r["agreement"]
        lines.append(
            f"| {r['rule']} | {r['runs']} | {100 * r['runs_share']:.1f} % | "
            f"{r['core_hours']:.3f} | {100 * r['core_hours_share']:.1f} % | "
            f"{a['same']} of {a['decisions']} ({100 * a['share']:.1f} %) | "
            + " | ".join(wl(r["table_7_1"]))
            + " |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Sweep both designs (unless told not to), compare, print and write the JSON."""
    p = argparse.ArgumentParser(
        prog="python -m epuck_swarm.analysis.replication_savings", description=__doc__
    )
    p.add_argument("design", type=Path, help="a design with a [replicate] table")
    p.add_argument("--out", type=Path, required=True, help="the sweep directory of both")
    p.add_argument("--workers", type=int, default=None, help="local worker processes")
    p.add_argument("--no-sweep", action="store_true", help="compare what DIR holds only")
    p.add_argument(
        "--targets", default="", help="other targets measured too: halfwidth=0.02,relative=0.1"
    )
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.add_argument("--json", action="store_true", help="print the JSON, not the tables")
    args = p.parse_args(argv)
    try:
        design = load_design(args.design)
        design.check()
        if design.replicate is None:
            raise ConfigError(str(args.design), "no [replicate]", "a design with [replicate]")
        extra = parse_targets(args.targets, design.replicate)
        if not args.no_sweep:
            sweep_both(design, args.out, args.workers, args.quiet or args.json)
        result = compare(design, args.out, extra)
    except ConfigError as e:
        print(f"replication_savings: error: {e}", file=sys.stderr)
        return 2
    (args.out / "savings.json").write_text(json.dumps(result, indent=1, default=str))
    print(json.dumps(result, indent=1, default=str) if args.json else markdown(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
