"""Per-run functions for sweep tests, importable by spawned worker processes by name."""

from __future__ import annotations

import os

from epuck_swarm.sweep import execute


def die_on_second_run(run):
    """The sweep's own per-run function, except that run index 1 kills its worker process."""
    if run.index == 1:
        os._exit(3)  # no exception, no clean-up: as a crash in C code or the OOM killer
    return execute(run)
