"""A file's controller in sweeps: every worker loads it itself, and refuses a changed file.

A sweep's workers (a process pool, or Dask's) receive only a run's configuration, which
carries the controller file's path and SHA-256; each worker loads the file on its first run
of it. These are real sweeps of real trials.
"""

from __future__ import annotations

import hashlib
import textwrap

import pytest

from epuck_swarm import registry
from epuck_swarm.design import load_design
from epuck_swarm.results import read_results
from epuck_swarm.sweep import run_sweep
from tests.helpers import require
from tests.test_plugins import forget, spinner_file  # noqa: F401  (forget: a fixture)

pytestmark = pytest.mark.slow


def design_file(folder, controller="spinner.py", levels="[1.0, -2.0]"):
    path = folder / "spin.toml"
    path.write_text(
        textwrap.dedent(
            f"""
            runs = 2
            steps = 20
            record_every = 10
            controller = "{controller}"
            [factors]
            size = [12]
            backend = ["continuous"]
            "param.spinner.left" = {levels}
            """
        )
    )
    return path


def test_pool_workers_load_the_file_and_results_name_its_hash(tmp_path, forget):  # noqa: F811
    source = spinner_file(tmp_path)
    forget.append("spinner")
    design = load_design(design_file(tmp_path))
    summary = run_sweep(design, tmp_path / "out", workers=2)
    assert (summary.mode, summary.ok, summary.failed) == ("processes", 4, 0)
    rows = read_results(tmp_path / "out", columns=["algorithm", "worker", "cfg.*"])
    digest = hashlib.sha256(source.read_bytes()).hexdigest()
    assert set(rows["algorithm"]) == {"spinner"}
    assert set(rows["cfg.controller_origin.kind"]) == {"file"}
    assert set(rows["cfg.controller_origin.sha256"]) == {digest}
    assert set(rows["cfg.controller"]) == {str(source.resolve())}
    assert sorted(rows["cfg.spinner.left"]) == [-2.0, -2.0, 1.0, 1.0]
    # the code's hash is part of each run's identity: edited code plans new runs
    source.write_text(source.read_text().replace("= -1.0", "= -1.5"))
    edited = load_design(design_file(tmp_path))
    assert not {r.run_id for r in edited.runs_of()} & {r.run_id for r in design.runs_of()}


def test_workers_refuse_a_file_that_changed_after_the_plan(tmp_path, forget):  # noqa: F811
    source = spinner_file(tmp_path)
    forget.append("spinner")
    design = load_design(design_file(tmp_path))  # planned with the file as it is now
    source.write_text(source.read_text() + "\n# changed after planning\n")
    summary = run_sweep(design, tmp_path / "out", workers=2)
    assert (summary.ok, summary.failed) == (0, 4)
    errors = read_results(tmp_path / "out", kind="errors")
    assert all("changed since the run was planned" in e for e in errors["error"])


def test_dask_workers_load_the_file_too(tmp_path, forget):  # noqa: F811
    require("distributed")
    spinner_file(tmp_path)
    forget.append("spinner")
    design = load_design(design_file(tmp_path, levels="[1.0]"))
    summary = run_sweep(design, tmp_path / "out", workers=2, scheduler="local")
    assert (summary.mode, summary.ok, summary.failed) == ("dask", 2, 0)
    rows = read_results(tmp_path / "out", columns=["worker", "cfg.controller_origin.kind"])
    assert set(rows["cfg.controller_origin.kind"]) == {"file"}


def test_report_reads_the_sweep_without_the_file(tmp_path, forget):  # noqa: F811
    from epuck_swarm.cli import main

    source = spinner_file(tmp_path)
    forget.append("spinner")
    path = design_file(tmp_path, levels="[1.0]")
    assert (
        main(["sweep", str(path), "--out", str(tmp_path / "out"), "--workers", "1", "--quiet"]) == 0
    )
    source.unlink()
    registry.unregister("spinner")
    assert main(["report", str(tmp_path / "out"), "--out", str(tmp_path / "rep")]) == 0
    assert "| spinner (left=1) | 2 |" in (tmp_path / "rep" / "report.md").read_text()
