"""The results store on real rows: batches, journal recovery, configs once, detail, old layout."""

import json
import os
import signal
import subprocess
import sys
import time

import pandas as pd
import pyarrow.parquet as pq
import pytest

from epuck_swarm import store
from epuck_swarm.cli import main
from epuck_swarm.design import load_design
from epuck_swarm.errors import ConfigError
from epuck_swarm.results import read_results
from epuck_swarm.sweep import execute, finished_ids, run_sweep

TINY = """\
runs = 3
steps = 20
record_every = 10
seed = 5

[factors]
algorithm = ["naive", "desert_ant"]
backend = ["grid"]
size = [10]
density = [0.2]
"""

COMPARED = ["seed", "E_P", "E_NP", "delivered_P", "delivered_NP", "n_robots", "config_id"]


@pytest.fixture(scope="module")
def design_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("store") / "tiny.toml"
    path.write_text(TINY)
    return path


@pytest.fixture(scope="module")
def rows(design_file):
    """The six real rows of the tiny design (two configurations x three runs)."""
    return [execute(run) for run in load_design(design_file).runs_of()]


def summary_rows(out):
    """Rows in the summary files, duplicates included (what read_results must not hide)."""
    files = store.table_files(out, "summary")
    return sum(pq.read_metadata(p).num_rows for p in files)


def test_batches_are_written_by_row_count(tmp_path, rows):
    with store.ResultStore(tmp_path, batch_rows=4) as s:
        for row in rows[:5]:
            s.add(row)
        assert len(store.table_files(tmp_path, "summary")) == 1  # 4 rows; the 5th waits
        assert finished_ids(tmp_path) == {r["run_id"] for r in rows[:5]}  # journal counts
    assert len(store.table_files(tmp_path, "summary")) == 2 and summary_rows(tmp_path) == 5
    assert not list((tmp_path / store.RESULTS).glob("journal-*"))


def test_batches_are_written_when_their_first_row_is_old(tmp_path, rows):
    now = [0.0]
    s = store.ResultStore(tmp_path, batch_rows=100, batch_seconds=10.0, clock=lambda: now[0])
    s.open()
    s.add(rows[0])
    now[0] = 9.0
    s.add(rows[1])
    assert store.table_files(tmp_path, "summary") == []
    now[0] = 10.5
    s.add(rows[2])
    assert summary_rows(tmp_path) == 3
    s.close()


def test_a_crash_after_the_batch_before_the_journal_reset_duplicates_nothing(tmp_path, rows):
    s = store.ResultStore(tmp_path, batch_rows=100)
    s.open()
    for row in rows[:4]:
        s.add(row)
    (journal,) = (tmp_path / store.RESULTS).glob("journal-*.jsonl")
    text = journal.read_text()
    s.flush()  # the batch is renamed into place ...
    journal.write_text(text)  # ... and the kill came before the journal was deleted
    with store.ResultStore(tmp_path) as again:
        assert again.ok == {r["run_id"] for r in rows[:4]}
        again.add(rows[4])
    df = read_results(tmp_path)
    assert summary_rows(tmp_path) == 5 and df["run_id"].is_unique


def test_a_torn_last_journal_line_is_dropped_and_its_run_runs_again(tmp_path, rows):
    s = store.ResultStore(tmp_path)
    s.open()
    for row in rows[:3]:
        s.add(row)
    (journal,) = (tmp_path / store.RESULTS).glob("journal-*.jsonl")
    journal.write_text(journal.read_text()[:-40])  # killed in the middle of the third line
    with store.ResultStore(tmp_path) as again:
        assert again.ok == {r["run_id"] for r in rows[:2]}


def test_configurations_are_stored_once_and_joined_back(tmp_path, design_file):
    run_sweep(load_design(design_file), tmp_path, workers=1)
    assert len(read_results(tmp_path, "configs")) == 2  # two configurations, six runs
    for path in store.table_files(tmp_path, "summary"):
        names = pq.read_schema(path).names
        assert not [n for n in names if store.is_config_column(n)]
        assert "cfg.world_meta.seed" in names  # per run, so in the summary
        assert not [n for n in names if store.is_detail_column(n)]
    df = read_results(tmp_path)
    assert len(df) == 6 and (df["cfg.size"] == 10).all()
    assert (df["cfg.algorithm"] == df["algorithm"]).all()
    assert json.loads(df["config_json"].iloc[0])["size"] == 10
    assert "world_meta" not in json.loads(df["config_json"].iloc[0])  # per run, not shared
    assert store.table_files(tmp_path, "detail") == []


def test_read_results_selects_columns(tmp_path, design_file):
    run_sweep(load_design(design_file), tmp_path, workers=1)
    assert read_results(tmp_path, columns=["run_id", "E_P"]).columns.tolist() == ["run_id", "E_P"]
    both = read_results(tmp_path, columns=["E_P", "cfg.steps", "series.*"])
    assert "config_hash" not in both and (both["cfg.steps"] == 20).all()
    assert {"series.t", "series.E_P"} <= set(both.columns)
    assert all(len(t) == 3 for t in both["series.t"])  # t = 0, 10, 20
    with pytest.raises(ConfigError, match="kind"):
        read_results(tmp_path, kind="everything")
    # a cfg.* pattern is the whole resolved configuration: the configs table's columns and
    # the per-run ones the summary keeps (the generated world's)
    whole = read_results(tmp_path)
    cfg = read_results(tmp_path, columns=["run_id", "cfg.*"])
    expected = sorted(c for c in whole.columns if c.startswith("cfg."))
    assert any(c.startswith("cfg.world_meta.") for c in expected)
    assert sorted(c for c in cfg.columns if c != "run_id") == expected


def test_detail_is_written_only_when_asked_for(tmp_path, design_file, capsys):
    out = tmp_path / "detail"
    assert main(["sweep", str(design_file), "--out", str(out), "--detail", "--quiet"]) == 0
    detail = read_results(out, "detail")
    summary = read_results(out)
    assert set(detail["run_id"]) == set(summary["run_id"]) and len(detail) == 6
    assert {"stuck_cells", "stuck_counts", "series.pickup_t"} <= set(detail.columns)
    assert not [c for c in summary.columns if store.is_detail_column(c)]
    text = design_file.read_text().replace("seed = 5", "seed = 5\ndetail = true")
    keyed = tmp_path / "keyed.toml"
    keyed.write_text(text)
    run_sweep(load_design(keyed), tmp_path / "keyed", workers=1)
    assert len(read_results(tmp_path / "keyed", "detail")) == 6


def _old_layout(out, rows):
    """A sweep directory as sweeps wrote it before the store: one part per run."""
    for row in rows:
        path = out / "parts" / row["run_id"][:2] / f"{row['run_id']}.parquet"
        path.parent.mkdir(parents=True, exist_ok=True)
        pd.DataFrame([row]).to_parquet(path, index=False)


def test_an_old_directory_is_refused_in_one_line_then_converted(tmp_path, rows, capsys):
    _old_layout(tmp_path, rows)
    with pytest.raises(ConfigError, match="epuck-swarm convert-results"):
        read_results(tmp_path)
    assert main(["report", str(tmp_path), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "convert-results" in err
    assert main(["convert-results", str(tmp_path), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["runs"] == 6
    assert not (tmp_path / "parts").exists()
    df = read_results(tmp_path).set_index("run_id").sort_index()
    old = pd.DataFrame(rows).set_index("run_id").sort_index()
    pd.testing.assert_frame_equal(df[COMPARED], old[COMPARED], check_dtype=False)
    assert (df["cfg.size"] == old["cfg.size"]).all()
    detail = read_results(tmp_path, "detail").set_index("run_id").sort_index()
    assert detail["stuck_cells"].map(list).tolist() == old["stuck_cells"].map(list).tolist()


CRASH = """\
runs = 40
steps = 60
record_every = 20
seed = 13

[factors]
algorithm = ["naive"]
backend = ["grid"]
size = [12]
"""


@pytest.mark.slow
def test_a_sigkilled_sweep_between_batches_loses_and_repeats_nothing(tmp_path):
    path = tmp_path / "crash.toml"
    path.write_text(CRASH)
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "epuck_swarm", "sweep", str(path), "--out", str(out)]
    cmd += ["--workers", "1", "--quiet"]
    proc = subprocess.Popen(cmd, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while len(finished_ids(out)) < 5:
            assert proc.poll() is None, "the sweep ended before it could be killed"
            assert time.monotonic() < deadline
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    done = finished_ids(out)
    assert 5 <= len(done) < 40 and store.table_files(out, "summary") == []  # journal only
    summary = run_sweep(load_design(path), out, workers=1)
    assert summary.skipped == len(done) and summary.executed == 40 - len(done)
    assert summary_rows(out) == 40
    whole = tmp_path / "whole"
    run_sweep(load_design(path), whole, workers=1)
    a = read_results(out).set_index("run_id").sort_index()
    b = read_results(whole).set_index("run_id").sort_index()
    pd.testing.assert_frame_equal(a[COMPARED], b[COMPARED])
    assert a["series.E_P"].map(list).tolist() == b["series.E_P"].map(list).tolist()
