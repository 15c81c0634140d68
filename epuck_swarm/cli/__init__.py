"""The ``epuck-swarm`` command line. Each subcommand lives in its own module here.

Every user error, a file that cannot be read or written (``OSError``) included, becomes one
line on stderr and exit code 2; no traceback. An unexpected
error (a bug) becomes one line naming the file its traceback was written to, and exit code 1.

Building the parser imports none of the heavy libraries (pandas, pyarrow, scipy, matplotlib,
numba, pymunk, rerun, optuna, dask): each subcommand imports what it needs in the function
that runs it, so ``--help`` and a short run start fast (``tests/test_startup.py`` holds it).
"""

from __future__ import annotations

import argparse
import importlib
import sys

from ..crash import TrialCrashed, one_line, write_report
from ..errors import ConfigError
from ..webots.errors import WebotsFault

#: Subcommands, in the order ``--help`` lists them; each is the module of its name (``-`` read
#: as ``_``) with ``add_parser(subparsers)``, which sets ``func`` (``args -> exit code``).
COMMANDS = (
    "run",
    "controllers",
    "bench",
    "world",
    "sweep",
    "tune",
    "report",
    "compare",
    "show",
    "convert-results",
)


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are a single line and exit code 2."""

    def error(self, message: str):  # noqa: D102
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    """The full parser with every subcommand."""
    parser = OneLineParser(
        prog="epuck-swarm",
        description="Prioritized foraging by e-puck swarms: continuous physics and grid world. "
        "With no arguments, runs the embedded demo trial.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=OneLineParser)
    for name in COMMANDS:
        importlib.import_module(f"{__name__}.{name.replace('-', '_')}").add_parser(sub)
    return parser


def os_error(e: OSError) -> str:
    """One line for a failed file operation: what failed, on which path."""
    where = ": ".join(str(f) for f in (e.filename, e.filename2) if f is not None)
    what = e.strerror or one_line(e)
    return f"{where}: {what}" if where else what


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script."""
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser()
    if not argv:
        argv = ["run", "--demo"]
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except ConfigError as e:
        print(f"epuck-swarm: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:  # a file the user named cannot be read or written: their error
        print(f"epuck-swarm: error: {os_error(e)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("epuck-swarm: interrupted", file=sys.stderr)
        return 130
    except TrialCrashed as e:
        print(f"epuck-swarm: error: {e}", file=sys.stderr)
        return 1
    except WebotsFault as e:  # a Webots script's fault with webots.strict: the user's code
        print(e.line, file=sys.stderr)
        return 1
    except Exception as e:  # noqa: BLE001  (a bug: report it in a file, not on the terminal)
        report = write_report(e, {"command": argv})
        print(
            f"epuck-swarm: internal error: {one_line(e)}; full traceback in {report}",
            file=sys.stderr,
        )
        return 1


if __name__ == "__main__":
    sys.exit(main())
