"""Sweeps end to end on real tiny trials: the store, resume, recorded failures, worker counts."""

import json
import socket

import pandas as pd
import pytest

import epuck_swarm.sweep as sweep_mod
from epuck_swarm import store
from epuck_swarm.cli import main
from epuck_swarm.design import load_design
from epuck_swarm.results import read_results
from epuck_swarm.sweep import SchedulerLost, finished_ids, run_sweep
from tests.helpers import require

#: Every test here runs a real sweep: the slow lane.
pytestmark = pytest.mark.slow

TINY = """\
description = "tiny sweep for the tests"
runs = 2
steps = 50
record_every = 25
seed = 11

[factors]
algorithm = ["naive"]
backend = ["continuous"]
size = [10]
density = [0.1]
ratio = [0.5]
swarm_density = [0.3, 0.5]
"""

COMPARED = ["seed", "E_P", "E_NP", "delivered_P", "delivered_NP", "n_robots", "config_id"]


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    root = tmp_path_factory.mktemp("sweep")
    path = root / "tiny.toml"
    path.write_text(TINY)
    return path


@pytest.fixture(scope="module")
def serial(tiny, tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    summary = run_sweep(load_design(tiny), out, workers=1, source=tiny)
    return out, summary


def by_run(df):
    return df.set_index("run_id").sort_index()


def test_rows_written_to_the_store(serial, tiny):
    out, summary = serial
    assert summary.executed == summary.ok == 4 and summary.failed == 0
    df = read_results(out)
    assert len(df) == 4 and df["run_id"].is_unique
    assert len(store.table_files(out, "summary")) == 1 == summary.batches  # one batch
    assert len(read_results(out, "configs")) == 2  # once per configuration
    assert set(df["factor.swarm_density"]) == {0.3, 0.5}
    assert (out / "design.toml").is_file() and (out / "design.source.toml").read_text() == TINY
    assert all(len(s) == 3 for s in df["series.t"])  # t = 0, 25, 50


def test_resume_executes_nothing_the_second_time(serial, tiny, capsys):
    out, _ = serial
    before = {p: p.stat().st_mtime_ns for p in (out / "results").rglob("*.parquet")}
    assert main(["sweep", str(tiny), "--out", str(out), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["executed"] == 0 and result["skipped"] == 4 and result["planned"] == 4
    assert {p: p.stat().st_mtime_ns for p in (out / "results").rglob("*.parquet")} == before


def test_same_results_with_one_and_two_workers(serial, tiny, tmp_path):
    out1, _ = serial
    summary = run_sweep(load_design(tiny), tmp_path, workers=2)
    assert summary.mode == "processes" and summary.ok == 4
    a, b = by_run(read_results(out1)), by_run(read_results(tmp_path))
    pd.testing.assert_frame_equal(a[COMPARED], b[COMPARED])
    assert a["series.E_P"].map(list).tolist() == b["series.E_P"].map(list).tolist()


def test_a_failing_run_is_recorded_and_the_sweep_goes_on(tiny, tmp_path, monkeypatch):
    design = load_design(tiny)
    doomed = next(design.runs_of())
    real = sweep_mod.run_one

    def flaky(spec, seed, *args, **kwargs):
        if seed == doomed.seed:
            raise RuntimeError("boom in the physics")
        return real(spec, seed, *args, **kwargs)

    monkeypatch.setattr(sweep_mod, "run_one", flaky)  # workers=1: runs in this process
    summary = run_sweep(design, tmp_path, workers=1)
    assert summary.ok == 3 and summary.failed == 1
    errors = read_results(tmp_path, kind="errors")
    assert errors["run_id"].tolist() == [doomed.run_id]
    assert errors["error"].iloc[0] == "RuntimeError: boom in the physics"
    assert "Traceback" in errors["traceback"].iloc[0]
    assert doomed.run_id not in finished_ids(tmp_path)
    monkeypatch.setattr(sweep_mod, "run_one", real)
    again = run_sweep(design, tmp_path, workers=1)  # the failed run is retried
    assert again.executed == 1 and again.ok == 1
    assert read_results(tmp_path, kind="errors").empty and len(read_results(tmp_path)) == 4


def test_dask_local_cluster_gives_the_same_rows(serial, tiny, tmp_path):
    require("distributed")
    out1, _ = serial
    summary = run_sweep(load_design(tiny), tmp_path, workers=2, scheduler="local")
    assert summary.mode == "dask" and summary.ok == 4
    a, b = by_run(read_results(out1)), by_run(read_results(tmp_path))
    pd.testing.assert_frame_equal(a[COMPARED], b[COMPARED])


def test_a_lost_dask_scheduler_stops_the_sweep_and_fails_no_run(tiny, tmp_path):
    distributed = require("distributed")
    cluster = distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    )

    def lose_the_scheduler(run, row):
        cluster.close()  # after the first stored run; three are still in flight

    try:
        with pytest.raises(SchedulerLost, match="went away mid-sweep .1 runs finished"):
            run_sweep(
                load_design(tiny),
                tmp_path,
                scheduler=cluster.scheduler_address,
                on_result=lose_the_scheduler,
            )
    finally:
        cluster.close()
    assert len(finished_ids(tmp_path)) == 1
    assert read_results(tmp_path, kind="errors").empty  # the cancelled runs did not fail


@pytest.mark.parametrize("address", ["foo", "bogus://x:1", "tcp://127.0.0.1:{port}"])
def test_a_bad_dask_scheduler_address_is_one_line(address, tiny, tmp_path, capsys):
    dask = require("dask")
    require("distributed")
    with socket.socket() as s:  # a port nothing listens on
        s.bind(("127.0.0.1", 0))
        address = address.format(port=s.getsockname()[1])
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        code = main(["sweep", str(tiny), "--out", str(tmp_path), "--scheduler", address, "--quiet"])
    assert code == 2
    err = capsys.readouterr().err
    assert err.startswith(f"epuck-swarm: error: --scheduler: {address!r} is not allowed; ")
    assert len(err.splitlines()) == 1 and "tcp://HOST:PORT" in err


def test_report_from_the_sweep_directory(serial, tmp_path):
    out, _ = serial
    assert main(["report", str(out), "--out", str(tmp_path)]) == 0
    text = (tmp_path / "report.md").read_text()
    assert "4 runs" in text and "Λ = 500 is not in the results" in text
    assert (tmp_path / "behaviour_all.png").is_file()
    assert (tmp_path / "missing_configurations.csv").is_file()
