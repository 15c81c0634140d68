"""Adaptive sweeps end to end on real tiny trials: worker counts, a kill, a failure, the report."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time

import pandas as pd
import pytest

import epuck_swarm.sweep as sweep_mod
from epuck_swarm import registry
from epuck_swarm.cli import main
from epuck_swarm.design import load_design, parse_design
from epuck_swarm.replicate import decide, select
from epuck_swarm.results import read_results
from epuck_swarm.sweep import finished_ids, run_sweep
from tests.helpers import require

pytestmark = pytest.mark.slow

#: Four cells of two algorithms whose E_P spreads differ, so that their counts differ (from
#: 3 to 8 with this seed): the test of equal rows is not one of equal fixed counts.
ADAPTIVE = """\
steps = 60
record_every = 30
seed = 5

[replicate]
measure = "E_P"
halfwidth = 0.08
min_runs = 3
max_runs = 12

[factors]
algorithm = ["naive", "desert_ant"]
backend = ["grid"]
size = [12]
density = [0.2, 0.5]
ratio = [0.5]
swarm_density = [0.3, 0.6]
"""

COMPARED = ["seed", "run_index", "E_P", "E_NP", "delivered_P", "n_robots", "config_id"]


@pytest.fixture(scope="module")
def design_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("adaptive") / "adaptive.toml"
    path.write_text(ADAPTIVE)
    return path


@pytest.fixture(scope="module")
def serial(design_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    summary = run_sweep(load_design(design_file), out, workers=1, source=design_file)
    return out, summary


def by_run(out):
    return read_results(out).set_index("run_id").sort_index()


def counts(out):
    return read_results(out).groupby("config_id").size().sort_index()


def check_counts(design, out):
    """Every cell holds exactly the count the rule gives its own values."""
    rows = read_results(out)
    sel = select(design, rows)
    assert sel.surplus == 0 and sel.undecided == 0 and len(sel.rows) == len(rows)
    for _, cell in sel.table.groupby(["density", "swarm_density"]):
        assert cell["runs"].nunique() == 1  # one count per cell, for every algorithm
    return sel


def test_counts_follow_the_rule_and_differ_between_cells(serial, design_file):
    out, summary = serial
    design = load_design(design_file)
    sel = check_counts(design, out)
    per_cell = sel.table.groupby(["density", "swarm_density"])["runs"].first()
    assert per_cell.nunique() >= 2 and per_cell.max() > 3  # not all at min_runs
    assert summary.planned == summary.executed == len(sel.rows) == per_cell.sum() * 2
    # The smallest n: one run fewer would miss the target in some configuration.
    rows = read_results(out)
    for (p, c), n in per_cell.items():
        if n == 3:
            continue
        cols = []
        for _, sub in rows[(rows["factor.density"] == p) & (rows["factor.swarm_density"] == c)
                           ].groupby("config_id"):  # fmt: skip
            cols.append(dict(zip(sub["run_index"], sub["E_P"], strict=True)))
        shorter = decide([{i: v for i, v in col.items() if i < n - 1} for col in cols],
                         design.replicate)  # fmt: skip
        assert (shorter.runs, shorter.decided) == (n, False)  # the look at n - 1 missed


def test_one_and_two_workers_give_the_same_rows_and_counts(serial, design_file, tmp_path):
    out1, _ = serial
    summary = run_sweep(load_design(design_file), tmp_path, workers=2)
    assert summary.mode == "processes"
    a, b = by_run(out1), by_run(tmp_path)
    pd.testing.assert_frame_equal(a[COMPARED], b[COMPARED])
    pd.testing.assert_series_equal(counts(out1), counts(tmp_path))


def test_a_dask_cluster_gives_the_same_rows_and_counts(serial, design_file, tmp_path):
    require("distributed")
    out1, _ = serial
    summary = run_sweep(load_design(design_file), tmp_path, workers=2, scheduler="local")
    assert summary.mode == "dask"
    pd.testing.assert_frame_equal(by_run(out1)[COMPARED], by_run(tmp_path)[COMPARED])


def test_a_sigkilled_adaptive_sweep_resumes_to_the_same_rows(serial, design_file, tmp_path):
    out1, _ = serial
    total = len(read_results(out1))
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "epuck_swarm", "sweep", str(design_file), "--out", str(out)]
    proc = subprocess.Popen([*cmd, "--workers", "2", "--quiet"], start_new_session=True)
    try:
        deadline = time.monotonic() + 300
        while len(finished_ids(out)) < total // 2:
            assert proc.poll() is None, "the sweep ended before it could be killed"
            assert time.monotonic() < deadline
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    done = finished_ids(out)
    assert total // 2 <= len(done) < total
    summary = run_sweep(load_design(design_file), out, workers=1)
    assert summary.skipped == len(done) and summary.executed == total - len(done)
    pd.testing.assert_frame_equal(by_run(out1)[COMPARED], by_run(out)[COMPARED])
    check_counts(load_design(design_file), out)


def test_a_failed_run_holds_its_cell_until_the_next_invocation(
    serial, design_file, tmp_path, monkeypatch
):
    out1, _ = serial
    design = load_design(design_file)
    doomed = next(design.runs_of())
    real = sweep_mod.run_one

    def flaky(spec, seed, *args, **kwargs):
        if seed == doomed.seed:
            raise RuntimeError("boom")
        return real(spec, seed, *args, **kwargs)

    monkeypatch.setattr(sweep_mod, "run_one", flaky)  # workers=1: runs in this process
    summary = run_sweep(design, tmp_path, workers=1)
    assert summary.failed == 1 and any("1 cells undecided" in n for n in summary.notes)
    monkeypatch.setattr(sweep_mod, "run_one", real)
    again = run_sweep(design, tmp_path, workers=1)
    assert again.failed == 0 and not any("undecided" in n for n in again.notes)
    pd.testing.assert_frame_equal(by_run(out1)[COMPARED], by_run(tmp_path)[COMPARED])


def test_runs_beyond_the_counts_are_surplus_and_left_out(serial, design_file, tmp_path):
    out1, _ = serial
    out = tmp_path / "both"
    shutil.copytree(out1, out)
    adaptive = load_design(design_file)
    fixed = parse_design({"runs": 6, "steps": 60, "record_every": 30, "seed": 5,
                          "factors": {k: list(v) for k, v in adaptive.factors}})  # fmt: skip
    run_sweep(fixed, out, workers=1)  # the cells that stopped below 6 get more runs
    extra = len(read_results(out)) - len(read_results(out1))
    assert extra > 0
    again = run_sweep(adaptive, out, workers=1)  # nothing needed: every count is decided
    assert again.executed == 0
    sel = select(adaptive, read_results(out))
    assert sel.surplus == extra
    pd.testing.assert_frame_equal(
        sel.rows.set_index("run_id").sort_index()[COMPARED], by_run(out1)[COMPARED]
    )
    report = tmp_path / "report"
    assert main(["report", str(out), "--out", str(report)]) == 0
    assert f"{extra} finished runs beyond their cell's count" in (report / "report.md").read_text()


def test_the_report_says_it_replicated_adaptively_and_lists_each_count(serial, tmp_path):
    out1, _ = serial
    assert main(["report", str(out1), "--out", str(tmp_path)]) == 0
    text = (tmp_path / "report.md").read_text()
    assert "Replicated adaptively" in text.split("## Coverage")[0]  # in the header
    assert "## Adaptive replication" in text
    table = pd.read_csv(tmp_path / "replication.csv")
    rows = read_results(out1)
    assert len(table) == 8 and table["runs"].sum() == len(rows)
    assert set(table["status"]) <= {"met", "max_runs"}
    met = table[table["status"] == "met"]
    assert (met["halfwidth"] <= met["target"]).all() and (table["target"] == 0.08).all()
    wins = pd.read_csv(tmp_path / "comparisons.csv")
    assert (wins["n_A"] == wins["n_B"]).all()  # one count per cell: equal samples


def test_the_savings_table_compares_with_the_fixed_design_on_shared_runs(
    serial, design_file, tmp_path, capsys
):
    from epuck_swarm.analysis import replication_savings

    out1, _ = serial
    out = tmp_path / "savings"
    shutil.copytree(out1, out)
    adaptive_runs = len(read_results(out1))
    argv = [str(design_file), "--out", str(out), "--quiet", "--json"]
    assert replication_savings.main([*argv, "--targets", "halfwidth=0.2"]) == 0
    result = json.loads(capsys.readouterr().out)
    own, loose = result["rules"]
    assert own["runs"] == adaptive_runs and result["fixed"]["runs"] == 8 * 12
    assert own["runs_share"] == pytest.approx(adaptive_runs / 96)
    assert loose["runs"] <= own["runs"] and "±0.2" in loose["rule"]
    assert 0 < own["core_hours_share"] < 1 and result["fixed"]["timed_runs"] == 96
    for entry in (own, loose):
        agree = entry["agreement"]
        assert agree["decisions"] == 4 and 0 <= agree["same"] <= 4  # a pair in each of 4 cells
        assert sum(agree["by_outcome"].values()) == 4
    assert json.loads((out / "savings.json").read_text())["rules"][0]["runs"] == adaptive_runs


AA = """\
steps = 60
record_every = 30
seed = 7

[replicate]
halfwidth = 0.08
min_runs = 3
max_runs = 8

[factors]
algorithm = ["naive"]
backend = ["grid"]
size = [12]
density = [0.2, 0.5]
ratio = [0.5]
"""


@pytest.fixture
def forget_twins():
    """Forget the copies an A/A run registers in this process (later tests list the catalogue)."""
    yield
    for name in ("naive~2", "naive~3"):
        registry.unregister(name)


def test_an_aa_design_compares_an_algorithm_with_its_copies(tmp_path, capsys, forget_twins):
    from epuck_swarm.analysis import replication_aa

    path = tmp_path / "aa.toml"
    path.write_text(AA)
    out = tmp_path / "aa"
    argv = [str(path), "--out", str(out), "--workers", "2", "--targets", "0.15"]
    assert replication_aa.main([*argv, "--simulate", "40", "--quiet", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert not [n for n in registry.names() if "~" in n]  # the copies are forgotten after
    rows = read_results(out / "naive")
    assert set(rows["algorithm"]) == {"naive", "naive~2", "naive~3"}
    assert rows["seed"].is_unique  # every name runs its own seeds
    for key in ("halfwidth=0.08", "halfwidth=0.15"):
        entry = result["targets"][key]
        assert entry["comparisons"] == 2 * 3  # two cells, three pairs of names
        assert 0 <= entry["false_wins"] <= entry["comparisons"]
        assert sum(b["comparisons"] for b in entry["by_band"].values()) == 6
    loose, tight = result["targets"]["halfwidth=0.15"], result["targets"]["halfwidth=0.08"]
    assert loose["mean_runs_per_configuration"] <= tight["mean_runs_per_configuration"]
    assert len(result["simulated"]) == 9  # three distributions at three half-widths
    for entry in result["targets"].values():  # the contrast: each name on its own count
        each = entry["per_configuration"]
        assert each["comparisons"] == 6
        assert each["mean_runs_per_configuration"] <= entry["mean_runs_per_configuration"]
    assert "| rule |" in replication_aa.markdown(result)
    # the tighter target of a copy is refused: its counts would need runs not swept
    assert (
        replication_aa.main([str(path), "--out", str(out), "--no-sweep", "--targets", "0.01"]) == 2
    )
