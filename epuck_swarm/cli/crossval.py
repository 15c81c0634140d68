"""``epuck-swarm compare DESIGN.toml --out DIR``: a whole design on both backends, compared.

The design's ``backend`` factor is replaced by both backends and paired (``same_seeds =
["backend"]``), so run i of a configuration is the same world, swarm and random streams on
the grid and on the continuous body. The runs go through the sweep engine: every finished
run is its own Parquet part in DIR, running the command again skips them, and ``--scheduler``
sends them to Dask. Then :mod:`epuck_swarm.analysis.crossval` compares the backends; ``epuck-swarm
report DIR`` adds the comparison (a scatter and the disagreeing configurations) to its report.
"""

from __future__ import annotations

import sys
from pathlib import Path

from ..backends import PAIRED
from ..design import Design, load_design
from ..errors import ConfigError, read_toml
from .common import check_executor_args, print_json
from .sweep import sweep_with_progress

#: compare's flags of the one-configuration form, which a design sets itself.
_SCENARIO_ONLY = (
    "algorithm",
    "distribution",
    "size",
    "density",
    "ratio",
    "tau",
    "swarm_density",
    "steps",
    "record_every",
    "seed",
    "runs",
    "plot",
    "stuck_map",
)


def is_design(source: str | None) -> bool:
    """Whether SOURCE names a design file (a TOML file with a ``[factors]`` table)."""
    if source is None or Path(source).suffix.lower() != ".toml" or not Path(source).is_file():
        return False
    return "factors" in read_toml(source, "design or scenario file", "SOURCE")


def paired_design(design: Design) -> Design:
    """``design`` on both backends with the same seeds."""
    return design.with_factor("backend", PAIRED).paired(("backend",))


def _check_flags(args) -> None:
    for name in _SCENARIO_ONLY:
        if getattr(args, name, None) is not None:
            flag = "--" + name.replace("_", "-")
            raise ConfigError(
                flag,
                getattr(args, name),
                "nothing with a DESIGN (the design file sets its factors, runs, steps and seeds)",
            )
    if getattr(args, "param", None):
        raise ConfigError(
            "--param",
            args.param[0],
            'nothing with a DESIGN (add a "param.<section>.<name>" factor to the design instead)',
        )
    if args.out is None:
        raise ConfigError("--out", None, "a directory for the runs (required with a DESIGN)")
    check_executor_args(args)


def cmd_compare_design(args) -> int:
    """Run the paired design (resumable), print the comparison; exit 1 if a run failed."""
    from epuck_swarm.analysis.crossval import cross_validation
    from epuck_swarm.analysis.frame import tidy

    from ..sweep import design_rows

    _check_flags(args)
    args.design = Path(args.source)
    design = load_design(args.design)
    design.check()
    for warning in design.warnings():
        print(f"warning: {args.design.name}: {warning}", file=sys.stderr)
    notes = design.notes()  # a configuration its controller cannot run is refused here
    for note in notes if not args.quiet else ():
        print(f"note: {note}", file=sys.stderr)
    design = paired_design(design)
    summary, failures = sweep_with_progress(design, args, "compare")
    rows, _ = design_rows(design, args.out)
    sweep = {
        "design": str(args.design),
        "out": str(args.out),
        "planned": summary.planned,
        "skipped": summary.skipped,
        "executed": summary.executed,
        "ok": summary.ok,
        "failed": summary.failed,
        "wall_seconds": summary.wall_seconds,
        "failures": failures,
        "notes": list(summary.notes),
    }
    df = tidy(rows) if len(rows) else rows
    if df.empty or not set(PAIRED) <= set(df["backend"]):
        raise ConfigError(
            "--out",
            str(args.out),
            "a directory where runs of both backends finished (every run failed: see DIR/errors)",
        )
    result = cross_validation(df)
    if args.json:
        print_json({**sweep, **result.as_json()})
    elif not args.quiet:
        print_comparison(result, sweep)
    return 1 if summary.failed else 0


def print_comparison(result, sweep: dict) -> None:
    """The comparison as text: agreement, wins per backend, the disagreeing configurations."""
    s = result.summary
    print(
        f"{sweep['design']}: {s['configurations']} configurations on both backends "
        f"({sweep['executed']} runs now, {sweep['skipped']} already finished), in "
        f"{sweep['out']}"
    )
    for text in s["time_mapping"].values():
        print(f"time mapping: {text}")
    rho = s["spearman_E_P"]
    rho_text = "undefined" if rho != rho else f"{rho:.3f}"  # NaN: under 3 configurations
    print(
        f"Spearman rank correlation of mean E_P: {rho_text}; algorithm "
        f"order agrees in {s['order_agreement']:.1%} of {s['order_cases']} cases; "
        f"{s['differing']} configurations differ (rank-sum p < 0.05)"
    )
    for backend, table in result.wins.items():
        cells = ", ".join(
            f"{r.variant} {r.wins_pct:.0f}/{r.losses_pct:.0f} %" for r in table.itertuples()
        )
        print(f"wins/losses {backend}: {cells}")
    for _, row in result.disagreeing().head(10).iterrows():
        label = " ".join(f"{'algorithm' if k == 'variant' else k}={row[k]}" for k in result.varying)
        print(
            f"  differs: {label}: E_P grid {row['E_P:grid']:.3f}, continuous "
            f"{row['E_P:continuous']:.3f} (p = {row['p_value']:.3f}, delta = "
            f"{row['effect']:+.2f})"
        )
    if sweep["failed"]:
        print(
            f"{sweep['failed']} runs failed; they are recorded in {sweep['out']}/errors; "
            "run the same command again to retry them",
            file=sys.stderr,
        )
