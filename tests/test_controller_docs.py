"""docs/controllers.md alone is enough: its controller, saved in an empty folder, runs.

The files the page asks a newcomer to save (``caller.py``, ``test_caller.py``, the design
and the study) are written to a temporary folder with nothing of the repository in it; then
the page's own commands run there, as the reader would type them, in fresh processes: the
unit tests, ``run --controller caller.py`` on both backends, a two-worker sweep, the
listing and a short study.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.docblocks import ROOT, fenced, saved_file
from tests.helpers import require

DOC = ROOT / "docs" / "controllers.md"
pytestmark = pytest.mark.slow


def cli(folder: Path, *argv: str) -> subprocess.CompletedProcess:
    """``epuck-swarm ARGV`` in ``folder``, as the reader runs it (no repository on the path)."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    return subprocess.run(
        [sys.executable, "-m", "epuck_swarm", *argv],
        cwd=folder,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    """A reader's empty folder holding only what the page says to save."""
    where = tmp_path_factory.mktemp("newcomer")
    for name in ("caller.py", "test_caller.py"):
        (where / name).write_text(saved_file(DOC, name), encoding="utf-8")
    (where / "callers.toml").write_text(fenced(DOC, "toml", "# callers.toml"))
    (where / "tune_caller.toml").write_text(fenced(DOC, "toml", "# tune_caller.toml"))
    return where


def test_the_page_s_unit_tests_pass_in_the_reader_s_folder(folder):
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "test_caller.py"],
        cwd=folder,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert "7 passed" in done.stdout


@pytest.mark.parametrize("backend", ["grid", "continuous"])
def test_run_controller_file_on_both_backends(folder, backend):
    done = cli(folder, "run", "--controller", "caller.py", "--backend", backend, "--size", "20",
               "--steps", "300", "--json")  # fmt: skip
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout)
    assert (out["algorithm"], out["backend"]) == ("caller", backend)
    origin = out["config"]["controller_origin"]
    digest = hashlib.sha256((folder / "caller.py").read_bytes()).hexdigest()
    assert origin["kind"] == "file" and origin["sha256"] == digest
    assert out["runs"][0]["calls"] > 0  # its own run total, declared by its measures


def test_the_page_s_design_sweeps_on_two_workers(folder):
    done = cli(folder, "sweep", "callers.toml", "--out", "out/callers", "--workers", "2", "--json")
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    assert (summary["mode"], summary["failed"]) == ("processes", 0)
    assert summary["ok"] == summary["planned"] == 9  # (2 caller + 1 naive) configs x 3 runs
    report = cli(folder, "report", "out/callers", "--out", "out/callers-report")
    assert report.returncode == 0, report.stderr
    text = (folder / "out" / "callers-report" / "report.md").read_text()
    assert "caller (follow_steps=3)" in text and "naive" in text


def test_the_listing_names_the_file_and_its_hash(folder):
    done = cli(folder, "controllers", "--json", "--controller", "caller.py")
    assert done.returncode == 0, done.stderr
    listing = {c["name"]: c for c in json.loads(done.stdout)["controllers"]}
    caller = listing["caller"]
    assert caller["origin"]["kind"] == "file" and caller["backends"] == ["continuous", "grid"]
    params = {p["name"]: p for p in caller["parameters"]}
    assert params["follow_steps"]["default"] == 5 and params["follow_steps"]["unit"] == "steps"
    assert {"naive", "honey_bee"} <= set(listing)


def test_the_page_s_study_tunes_it(folder):
    require("optuna")
    done = cli(folder, "tune", "tune_caller.toml", "--out", "out/tune", "--trials", "2",
               "--workers", "1", "--json")  # fmt: skip
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout)
    assert out["complete"] == 2 and "param.caller.follow_steps" in out["best_params"]


def test_compare_runs_it_on_both_backends(folder):
    done = cli(folder, "compare", "--controller", "caller.py", "--size", "15", "--steps", "100",
               "--plot", "out/compare.png", "--json")  # fmt: skip
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout)
    assert out["algorithm"] == "caller" and set(out["backends"]) == {"grid", "continuous"}
    assert (folder / "out" / "compare.png").is_file()
