"""Start-up: a command imports only what it needs (the parser none of the heavy libraries)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

#: Libraries that cost a large part of a second or more to import.
HEAVY = (
    "pandas",
    "pyarrow",
    "scipy",
    "matplotlib",
    "numba",
    "pymunk",
    "optuna",
    "dask",
    "distributed",
    "rerun",
    "imageio",
)

#: Runs ``main`` on each argv in turn in one fresh interpreter and prints, per argv, its exit
#: code and the heavy modules imported so far (the parser alone first, for argv null).
PROBE = """
import contextlib, io, json, sys
from epuck_swarm.cli import build_parser, main
heavy = json.loads(sys.argv[2])
out = []
for argv in json.loads(sys.argv[1]):
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        try:
            code = 0 if argv is None else main(argv)
        except SystemExit as e:
            code = e.code
    if argv is None:
        build_parser()
    out.append({"code": code, "imported": [m for m in heavy if m in sys.modules]})
print(json.dumps(out))
"""


def imported_by(*argvs: list[str] | None) -> list[dict]:
    """Exit code and heavy modules imported after each ``epuck-swarm ARGV``, in one process."""
    done = subprocess.run(
        [sys.executable, "-c", PROBE, json.dumps(argvs), json.dumps(HEAVY)],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    return json.loads(done.stdout)


HELPS = [
    ["--help"],
    *([name, "--help"] for name in ("run", "bench", "sweep", "tune", "report", "compare", "show")),
    *(["world", action, "--help"] for action in ("generate", "info", "show")),
]


def test_the_parser_and_every_help_import_no_heavy_library():
    got = imported_by(None, *HELPS)
    assert got == [{"code": 0, "imported": []}] * (1 + len(HELPS))


@pytest.mark.slow
def test_a_grid_run_imports_only_scipy_and_numba(tmp_path):
    # the recorder's accessible environment needs scipy.ndimage and the grid's sensing and
    # moves are numba kernels; nothing else is needed without --out (pandas), --frames
    # (matplotlib) or the continuous backend (pymunk)
    got = imported_by(["run", "--backend", "grid", "--steps", "3", "--size", "12", "--quiet"])
    assert got == [{"code": 0, "imported": ["scipy", "numba"]}]


@pytest.mark.slow
def test_a_run_with_out_imports_pandas(tmp_path):
    out = str(tmp_path / "r.parquet")
    argv = ["run", "--backend", "grid", "--steps", "3", "--size", "12", "--quiet", "--out", out]
    [got] = imported_by(argv)
    assert got["code"] == 0 and "pandas" in got["imported"] and "matplotlib" not in got["imported"]
