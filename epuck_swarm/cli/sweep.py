"""``epuck-swarm sweep``: every run of a design, resumable, on local processes or Dask."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING

from ..design import Design, load_design
from ..errors import ConfigError
from .common import add_executor_flags, check_executor_args, print_json

if TYPE_CHECKING:  # the sweep engine (pandas, process pools) is imported when a sweep runs
    from ..sweep import SweepSummary


def add_parser(sub) -> None:
    """Register the ``sweep`` subcommand."""
    p = sub.add_parser(
        "sweep",
        help="run every configuration of a design (resumable)",
        description="Run a design (TOML: runs, steps, seed, [factors]). Each finished run is "
        "recorded at once in DIR's journal and written with its batch into DIR/results/; "
        "running the same command again skips finished runs and retries failed ones. See "
        "docs/sweeps.md.",
    )
    p.add_argument("design", type=Path, metavar="DESIGN", help="a design file (.toml)")
    p.add_argument(
        "--out",
        type=Path,
        required=True,
        metavar="DIR",
        help="sweep directory (results/, design.toml)",
    )
    add_executor_flags(p)
    p.add_argument(
        "--detail",
        action="store_true",
        help="also store each run's stuck map and pickup events in DIR/results/detail/ "
        "(about 50 kB a run at Lambda = 500; the design key detail = true does the same)",
    )
    p.add_argument(
        "--checkpoint-every",
        type=int,
        default=0,
        metavar="K",
        help="each run writes a checkpoint every K steps under DIR/checkpoints/, so that a "
        "killed sweep resumes its unfinished runs mid-run (docs/checkpoints.md)",
    )
    p.set_defaults(func=cmd_sweep)


def cmd_sweep(args) -> int:
    """Run the sweep; exit 1 if a run failed in this invocation (it is recorded)."""
    check_executor_args(args)
    if getattr(args, "checkpoint_every", 0) < 0:
        raise ConfigError("--checkpoint-every", args.checkpoint_every, "an integer >= 0 (steps)")
    design = load_design(args.design)
    design.check()
    for warning in design.warnings():
        print(f"warning: {args.design.name}: {warning}", file=sys.stderr)
    notes = design.notes()  # a configuration its controller cannot run is refused here
    for note in notes if not args.quiet else ():
        print(f"note: {note}", file=sys.stderr)
    summary, failures = sweep_with_progress(design, args, "sweep")
    if args.json:
        print_json(
            {
                "design": str(args.design),
                "out": str(args.out),
                "planned": summary.planned,
                "skipped": summary.skipped,
                "executed": summary.executed,
                "ok": summary.ok,
                "failed": summary.failed,
                "wall_seconds": summary.wall_seconds,
                "mode": summary.mode,
                "workers": summary.workers,
                "runs_per_second": (
                    summary.executed / summary.wall_seconds if summary.wall_seconds > 0 else None
                ),
                "failures": failures,
                "notes": list(summary.notes),
                "store_seconds": summary.store_seconds,
                "batches": summary.batches,
            }
        )
    elif not args.quiet:
        for note in summary.notes:
            print(f"note: {note}", file=sys.stderr)
        rate = summary.executed / summary.wall_seconds if summary.wall_seconds > 0 else 0.0
        print(
            f"{summary.executed} runs executed ({summary.ok} ok, {summary.failed} failed) "
            f"in {summary.wall_seconds:.1f} s ({rate:.2f} runs/s, {summary.mode}); "
            f"{summary.skipped} skipped as finished; results in {args.out}"
        )
        if summary.failed:
            print(
                f"failed runs are recorded in {args.out / 'results' / 'errors'}; run the same "
                "command again to retry them",
                file=sys.stderr,
            )
    return 1 if summary.failed else 0


def sweep_with_progress(design: Design, args, desc: str) -> tuple[SweepSummary, list[str]]:
    """:func:`run_sweep` of ``design`` into ``args.out`` with a progress bar (unless quiet).

    Shared by ``sweep`` and ``compare DESIGN``; returns the summary and the failed runs'
    one-line descriptions.
    """
    from ..sweep import run_sweep

    chatty = not (args.quiet or args.json)
    bar = None
    failures: list[str] = []

    def on_start(planned: int, skipped: int) -> None:
        nonlocal bar
        # The directory is ours now. Compiled here, once, before any run: the workers find
        # the kernels in the cache (rather than each compiling them on its first run), and
        # the bar's rate is the runs' own.
        from ..compiling import warm_up, watch

        say = None if args.quiet else (lambda line: print(f"note: {line}", file=sys.stderr))
        with watch(say):
            warm_up(_sample_specs(design))
        if chatty:
            from tqdm import tqdm

            at_most = "at most " if design.replicate is not None else ""
            print(
                f"{args.design}: {at_most}{planned} runs planned, {skipped} already finished",
                file=sys.stderr,
            )
            bar = tqdm(
                total=planned,
                initial=skipped,
                desc=desc,
                unit="run",
                file=sys.stderr,
                dynamic_ncols=True,
                mininterval=0.5,
                smoothing=0.05,
            )

    def on_plan(planned: int) -> None:  # an adaptive design's bound, lowered
        if bar:
            bar.total = planned
            bar.refresh()

    def on_result(run, row) -> None:
        if row.get("status") != "ok":
            failures.append(f"{run.run_id} ({run.config.label()}): {row.get('error')}")
            if chatty:
                (bar.write if bar else print)(f"run failed: {failures[-1]}", file=sys.stderr)
        if bar:
            bar.update(1)

    try:
        summary = run_sweep(
            design,
            args.out,
            workers=args.workers,
            scheduler=args.scheduler,
            source=args.design,
            on_result=on_result,
            on_start=on_start,
            on_plan=on_plan,
            checkpoint_every=getattr(args, "checkpoint_every", 0),
            detail=True if getattr(args, "detail", False) else None,
            command=desc,
        )
    finally:
        if bar:
            bar.close()
    return summary, failures


def _sample_specs(design: Design) -> list:
    """One RunSpec per algorithm and backend of ``design`` (what compiling needs)."""
    out, seen = [], set()
    for config in design.configurations():
        v = config.as_dict()
        key = (v.get("algorithm"), v.get("backend"))
        if key in seen or "from" in v:
            continue
        seen.add(key)
        try:
            out.append(config.spec())
        except ConfigError:
            continue  # the run records its error
    return out
