"""``epuck-swarm report``: the algorithms.md §7 measures of a sweep as Markdown, PNGs and CSVs."""

from __future__ import annotations

import sys
from pathlib import Path

from ..design import load_design
from ..errors import ConfigError
from ..replicate import select
from .common import check_output_dir, print_json

#: What the report reads of each summary row (``*`` is a prefix): identity, outcome, the
#: measures it tabulates, the factors and the time series, and of the configuration what
#: names the factors a design left at their defaults and the JSON the cross-validation's
#: time mapping reads. Not the other per-run totals, nor ``results/detail/``: a million
#: rows of every column would not fit the report's memory.
REPORT_COLUMNS = (
    "run_id",
    "config_id",
    "design_config",
    "run_index",
    "seed",
    "status",
    "worker",
    "algorithm",
    "backend",
    "from",
    "E_P",
    "E_NP",
    "n_robots",
    "items_P",
    "items_NP",
    "delivered_P",
    "delivered_NP",
    "step_seconds",
    "wall_seconds",
    "stuck_share",
    "dances",
    "recruits",
    "factor.*",
    "series.*",
    "cfg.algorithm",
    "cfg.backend",
    "cfg.size",
    "cfg.density",
    "cfg.ratio",
    "cfg.distribution",
    "cfg.tau",
    "cfg.swarm_density",
    "cfg.steps",
    "cfg.faults.*",
    "config_json",
)


def add_parser(sub) -> None:
    """Register the ``report`` subcommand."""
    p = sub.add_parser(
        "report",
        help="analyse a sweep directory (Markdown, PNG, CSV)",
        description="Wins and losses, F_r and F_epsilon, S_c and S_p, behaviour over time, "
        "time budgets: a Markdown report with its figures and every table as CSV. Works on a "
        "partial sweep: missing configurations are listed and skipped.",
    )
    p.add_argument(
        "directory",
        type=Path,
        metavar="DIR",
        help="a sweep directory (epuck-swarm sweep --out), or a folder of Parquet result files",
    )
    p.add_argument(
        "--out",
        type=Path,
        required=True,
        metavar="REPORT_DIR",
        help="where report.md, the PNGs and the CSVs go",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_report)


def cmd_report(args) -> int:
    """Read the summary rows, the errors and the design; write the report."""
    from epuck_swarm.analysis.report import build_report

    from ..results import read_results
    from ..sweep import design_rows

    if not args.directory.is_dir():
        raise ConfigError("DIR", str(args.directory), "an existing sweep directory")
    check_output_dir(args.out)
    design_file = args.directory / "design.toml"
    planned = runs = replication = None
    header = [f"Results: `{args.directory}`."]
    extra = 0
    if design_file.is_file():
        design = load_design(design_file)
        configs = design.configurations()
        planned = [c.canonical() for c in configs]
        runs = design.runs
        each = (
            f"{design.replicate.min_runs} to {design.replicate.max_runs}"
            if design.replicate
            else design.runs
        )
        header.append(
            f"Design: {design.description or '(no description)'}; "
            f"{len(configs)} configurations × {each} runs, {design.steps} "
            f"steps, base seed {design.seed}."
        )
        if design.sample is not None:
            header.append(
                f"A sample: {design.sample} of the design's {len(design.sampled_from())} "
                "configurations, drawn uniformly (the `sample` key); tables and tests cover "
                "the sample only."
            )
        rows, extra = design_rows(design, args.directory, columns=REPORT_COLUMNS)
        errors, _ = design_rows(design, args.directory, kind="errors")
        if extra:
            header.append(
                f"{extra} result rows from an earlier design are not in this one and are left out."
            )
        if design.replicate is not None:
            replication = select(design, rows)
            rows = replication.rows
            header.append(
                f"Replicated adaptively (the `[replicate]` key): each design cell ran "
                f"{design.replicate.describe()} for every algorithm of the cell; "
                f"{len(rows)} runs used (per configuration: the Adaptive replication section)."
            )
    else:
        rows = read_results(args.directory, columns=REPORT_COLUMNS, field="DIR")
        errors = read_results(args.directory, kind="errors")
        header.append(
            "No design.toml: the planned configurations are unknown, so missing "
            "cells are not listed."
        )
    path = build_report(
        rows,
        args.out,
        errors=errors,
        planned=planned,
        runs=runs,
        title=f"Sweep report: {args.directory.name}",
        header=header,
        replication=replication,
    )
    if args.json:
        print_json(
            {
                "report": str(path),
                "runs": len(rows),
                "errors": len(errors),
                "left_out": extra,
                "files": sorted(p.name for p in args.out.iterdir()),
            }
        )
    else:
        print(f"report: {path} ({len(rows)} runs, {len(errors)} errors)", file=sys.stderr)
    return 0
