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

PROBE = """
import contextlib, io, json, sys
from epuck_swarm.cli import build_parser, main
argv = json.loads(sys.argv[1])
out = io.StringIO()
with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
    try:
        code = main(argv) if argv else (build_parser(), 0)[1]
    except SystemExit as e:
        code = e.code
heavy = json.loads(sys.argv[2])
print(json.dumps({"code": code, "imported": [m for m in heavy if m in sys.modules]}))
"""


def imported_by(*argv: str) -> dict:
    """Exit code and heavy modules imported by ``epuck-swarm ARGV`` in a fresh interpreter."""
    done = subprocess.run(
        [sys.executable, "-c", PROBE, json.dumps(argv), json.dumps(HEAVY)],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    return json.loads(done.stdout)


@pytest.mark.parametrize(
    "argv",
    [
        (),  # the parser itself
        ("--help",),
        ("run", "--help"),
        ("sweep", "--help"),
        ("tune", "--help"),
        ("show", "--help"),
        ("bench", "--help"),
        ("compare", "--help"),
        ("report", "--help"),
        ("world", "info", "--help"),
    ],
    ids=lambda a: " ".join(a) or "parser",
)
def test_the_parser_imports_no_heavy_library(argv):
    assert imported_by(*argv) == {"code": 0, "imported": []}


def test_a_grid_run_imports_only_scipy(tmp_path):
    # the recorder's accessible environment needs scipy.ndimage; nothing else is needed
    # without --out (pandas), --frames (matplotlib) or the continuous backend (pymunk, numba)
    got = imported_by("run", "--backend", "grid", "--steps", "3", "--size", "12", "--quiet")
    assert got == {"code": 0, "imported": ["scipy"]}


def test_a_run_with_out_imports_pandas(tmp_path):
    out = str(tmp_path / "r.parquet")
    got = imported_by(
        "run", "--backend", "grid", "--steps", "3", "--size", "12", "--quiet", "--out", out
    )
    assert got["code"] == 0 and "pandas" in got["imported"] and "matplotlib" not in got["imported"]
