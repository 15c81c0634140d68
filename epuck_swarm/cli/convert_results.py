"""``epuck-swarm convert-results``: a sweep directory of per-run parts into the results store."""

from __future__ import annotations

import sys
from pathlib import Path

from ..errors import ConfigError
from .common import print_json


def add_parser(sub) -> None:
    """Register the ``convert-results`` subcommand."""
    p = sub.add_parser(
        "convert-results",
        help="convert a sweep directory of one Parquet part per run (older layout)",
        description="Move the per-run parts of DIR (parts/, errors/) into DIR/results/, the "
        "batched store that sweep, tune and report use; the parts are deleted once every row "
        "is in the store. Resumable: run it again after an interruption. See docs/sweeps.md.",
    )
    p.add_argument("directory", type=Path, metavar="DIR", help="the sweep or study directory")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_convert)


def cmd_convert(args) -> int:
    """Convert DIR in place."""
    from ..convert import convert

    if not args.directory.is_dir():
        raise ConfigError("DIR", str(args.directory), "an existing sweep directory")
    done = convert(args.directory)
    if args.json:
        print_json(
            {
                "out": str(args.directory),
                "runs": done.runs,
                "errors": done.errors,
                "skipped": done.skipped,
                "batches": done.batches,
            }
        )
    else:
        print(
            f"{args.directory}: {done.runs} runs and {done.errors} error rows moved into "
            f"results/ ({done.batches} batch files; {done.skipped} already there)",
            file=sys.stderr,
        )
    return 0
