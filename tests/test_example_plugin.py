"""The example plugin (examples/controller-package), installed with pip, runs by its name.

It is a package of its own that declares the ``levy`` controller under the entry-point group
``epuck_swarm.controllers``; nothing in epuck-swarm names it. ``.ci/run`` installs it
(``pip install ./examples/controller-package``); without it these tests are skipped with
that command, and fail under ``EPUCK_SWARM_REQUIRE_ALL=1``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest

from tests.docblocks import ROOT, saved_file
from tests.helpers import require

pytestmark = pytest.mark.slow
PACKAGE = ROOT / "examples" / "controller-package"


@pytest.fixture(autouse=True)
def installed():
    require("levy_forager")


def cli(folder, *argv: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    return subprocess.run(
        [sys.executable, "-m", "epuck_swarm", *argv],
        cwd=folder,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )


@pytest.mark.parametrize("backend", ["grid", "continuous"])
def test_it_runs_by_name_on_both_backends(tmp_path, backend):
    done = cli(tmp_path, "run", "--algorithm", "levy", "--backend", backend, "--size", "20",
               "--steps", "300", "--param", "levy.mu=1.8", "--json")  # fmt: skip
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout)
    assert out["algorithm"] == "levy" and out["config"]["levy"]["mu"] == 1.8
    origin = out["config"]["controller_origin"]
    assert origin["kind"] == "plugin" and origin["package"] == "epuck-swarm-levy 0.1.0"
    assert origin["source"] == "levy_forager:SPEC" and len(origin["sha256"]) == 64
    assert out["runs"][0]["delivered_P"] + out["runs"][0]["delivered_NP"] > 0


def test_it_sweeps_by_name_on_two_workers(tmp_path):
    (tmp_path / "levy.toml").write_text(
        textwrap.dedent(
            """
            runs = 3
            steps = 200
            record_every = 100
            [factors]
            algorithm = ["levy", "naive"]
            backend = ["grid"]
            size = [20]
            """
        )
    )
    done = cli(tmp_path, "sweep", "levy.toml", "--out", "out", "--workers", "2", "--json")
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    assert (summary["mode"], summary["ok"], summary["failed"]) == ("processes", 6, 0)
    from epuck_swarm.results import read_results

    rows = read_results(
        tmp_path / "out", columns=["algorithm", "worker", "cfg.controller_origin.*"]
    )
    levy = rows[rows["algorithm"] == "levy"]
    assert len(levy) == 3 and set(levy["cfg.controller_origin.kind"]) == {"plugin"}


def test_the_listing_gives_the_plugin_and_a_file_controller(tmp_path):
    (tmp_path / "caller.py").write_text(saved_file(ROOT / "docs" / "controllers.md", "caller.py"))
    done = cli(tmp_path, "controllers", "--json", "--controller", "caller.py")
    assert done.returncode == 0, done.stderr
    listing = {c["name"]: c for c in json.loads(done.stdout)["controllers"]}
    assert listing["levy"]["origin"]["kind"] == "plugin"
    assert listing["caller"]["origin"]["kind"] == "file"
    mu = next(p for p in listing["levy"]["parameters"] if p["name"] == "mu")
    assert mu["default"] == 2.0 and mu["range"]["low_open"] and mu["range"]["high"] == 3


def test_its_own_unit_tests_pass():
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "tests"],
        cwd=PACKAGE,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stdout + done.stderr


def test_dask_workers_find_it_by_name(tmp_path):
    require("distributed")
    from epuck_swarm.design import parse_design
    from epuck_swarm.results import read_results
    from epuck_swarm.sweep import run_sweep

    design = parse_design(
        {
            "runs": 2,
            "steps": 100,
            "factors": {"algorithm": ["levy"], "backend": ["grid"], "size": [15]},
        }  # fmt: skip
    )
    summary = run_sweep(design, tmp_path / "out", workers=2, scheduler="local")
    assert (summary.mode, summary.ok, summary.failed) == ("dask", 2, 0)
    rows = read_results(tmp_path / "out", columns=["algorithm", "cfg.controller_origin.kind"])
    assert set(rows["cfg.controller_origin.kind"]) == {"plugin"}
