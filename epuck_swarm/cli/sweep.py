"""``epuck-swarm sweep``: every run of a design, resumable, on local processes or Dask."""

from __future__ import annotations

import sys
from pathlib import Path

from ..design import load_design
from ..errors import ConfigError
from ..sweep import LOCAL_DASK, run_sweep
from .common import print_json


def add_parser(sub) -> None:
    """Register the ``sweep`` subcommand."""
    p = sub.add_parser(
        "sweep", help="run every configuration of a design (resumable)",
        description="Run a design (TOML: runs, steps, seed, [factors]). Each finished run is "
        "written at once as its own Parquet part in DIR; running the same command again skips "
        "finished runs and retries failed ones. See docs/sweeps.md.",
    )
    p.add_argument("design", type=Path, metavar="DESIGN", help="a design file (.toml)")
    p.add_argument("--out", type=Path, required=True, metavar="DIR",
                   help="sweep directory (parts/, errors/, design.toml)")
    p.add_argument("--workers", type=int, metavar="N",
                   help="local worker processes (default: the usable CPUs; 1 runs in this "
                   "process); with --scheduler local, the LocalCluster's workers")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="send the runs to a Dask cluster, e.g. tcp://host:8786; 'local' starts "
                   "a Dask LocalCluster here")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_sweep)


def cmd_sweep(args) -> int:
    """Run the sweep; exit 1 if a run failed in this invocation (it is recorded)."""
    if args.workers is not None and args.workers < 1:
        raise ConfigError("--workers", args.workers, "an integer >= 1")
    if args.scheduler and args.scheduler != LOCAL_DASK and args.workers is not None:
        raise ConfigError("--workers", args.workers, "nothing with a remote --scheduler (the "
                          "cluster's workers decide)")
    design = load_design(args.design)
    design.check()
    if args.out.exists() and not args.out.is_dir():
        raise ConfigError("--out", str(args.out), "a directory")
    chatty = not (args.quiet or args.json)
    bar = None
    failures: list[str] = []

    def on_start(planned: int, skipped: int) -> None:
        nonlocal bar
        if chatty:
            from tqdm import tqdm

            print(f"{args.design}: {planned} runs planned, {skipped} already finished",
                  file=sys.stderr)
            bar = tqdm(total=planned, initial=skipped, desc="sweep", unit="run",
                       file=sys.stderr, dynamic_ncols=True, mininterval=0.5, smoothing=0.05)

    def on_result(run, row) -> None:
        if row.get("status") != "ok":
            failures.append(f"{run.run_id} ({run.config.label()}): {row.get('error')}")
            if chatty:
                (bar.write if bar else print)(f"run failed: {failures[-1]}", file=sys.stderr)
        if bar:
            bar.update(1)

    try:
        summary = run_sweep(design, args.out, workers=args.workers, scheduler=args.scheduler,
                            source=args.design, on_result=on_result, on_start=on_start)
    finally:
        if bar:
            bar.close()
    if args.json:
        print_json({"design": str(args.design), "out": str(args.out),
                    "planned": summary.planned, "skipped": summary.skipped,
                    "executed": summary.executed, "ok": summary.ok, "failed": summary.failed,
                    "wall_seconds": summary.wall_seconds, "mode": summary.mode,
                    "workers": summary.workers,
                    "runs_per_second": (summary.executed / summary.wall_seconds
                                        if summary.wall_seconds > 0 else None),
                    "failures": failures, "notes": list(summary.notes)})
    elif not args.quiet:
        for note in summary.notes:
            print(f"note: {note}", file=sys.stderr)
        rate = summary.executed / summary.wall_seconds if summary.wall_seconds > 0 else 0.0
        print(f"{summary.executed} runs executed ({summary.ok} ok, {summary.failed} failed) "
              f"in {summary.wall_seconds:.1f} s ({rate:.2f} runs/s, {summary.mode}); "
              f"{summary.skipped} skipped as finished; results in {args.out}")
        if summary.failed:
            print(f"failed runs are recorded in {args.out / 'errors'}; run the same command "
                  "again to retry them", file=sys.stderr)
    return 1 if summary.failed else 0
