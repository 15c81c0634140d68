"""Crash reports: an unexpected error becomes one line for the user and a file for the bug.

A trial that raises (a bug, not bad input) must not end a command with a raw traceback. The
traceback goes to a file, together with everything needed to reproduce the run (its seed and
resolved configuration), and the command prints one line that names the run and the file.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
import traceback
from pathlib import Path
from typing import Any

#: Environment variable naming the folder crash reports go to (default: the temp folder).
CRASH_DIR_ENV = "EPUCK_SWARM_CRASH_DIR"


def crash_dir() -> Path:
    """Where crash reports are written: ``$EPUCK_SWARM_CRASH_DIR`` or ``<tmp>/epuck-swarm``."""
    env = os.environ.get(CRASH_DIR_ENV)
    return Path(env) if env else Path(tempfile.gettempdir()) / "epuck-swarm"


def one_line(error: BaseException) -> str:
    """``Type: first line of the message``."""
    text = str(error).splitlines()[0] if str(error) else ""
    return f"{type(error).__name__}: {text}" if text else type(error).__name__


def write_report(error: BaseException, context: dict[str, Any], stem: str = "crash") -> Path:
    """Write the traceback of ``error`` and ``context`` (JSON) to a new file; its path.

    Never raises: if the folder is unwritable the report goes to the temp folder instead.
    """
    text = "".join(traceback.format_exception(error))
    body = (
        f"epuck-swarm crash report, {time.strftime('%Y-%m-%d %H:%M:%S %Z')}\n\n"
        f"context:\n{json.dumps(context, indent=2, default=str)}\n\ntraceback:\n{text}"
    )
    name = f"{stem}-{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}.txt"
    for folder in (crash_dir(), Path(tempfile.gettempdir())):
        try:
            folder.mkdir(parents=True, exist_ok=True)
            path = folder / name
            path.write_text(body, encoding="utf-8")
            return path
        except OSError:
            continue
    return Path(os.devnull)


class TrialCrashed(Exception):
    """A trial raised an unexpected error; the report file holds its traceback.

    Args:
        seed: the run's seed.
        summary: a short description of the configuration.
        report: the crash report file.
        error: the original error.
    """

    def __init__(self, seed: int, summary: str, report: Path, error: BaseException):
        self.seed = seed
        self.summary = summary
        self.report = report
        self.error = error
        super().__init__(
            f"the run with seed {seed} ({summary}) failed with {one_line(error)}; "
            f"full traceback in {report}"
        )


def describe(spec) -> str:
    """A one-line description of a RunSpec, enough to recognise and repeat the run."""
    where = (
        f"world {spec.world}"
        if spec.world
        else (f"{spec.distribution} Lambda={spec.size} p={spec.density} r={spec.ratio}")
    )
    params = "".join(
        f" --param {s}.{k}={v}"
        for s, kv in sorted(spec.params.items())
        for k, v in sorted(kv.items())
    )
    return (
        f"{spec.algorithm} on {spec.backend}, {where} tau0={spec.tau} "
        f"c={spec.swarm_density}, {spec.steps} steps{params}"
    )
