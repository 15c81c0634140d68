"""Reliability: bit-identical sweeps across processes and worker counts, SIGKILL-safe resume."""

import os
import signal
import subprocess
import sys
import time

import pandas as pd
import pytest

from epuck_swarm import registry
from epuck_swarm.contract import Kind
from epuck_swarm.design import load_design
from epuck_swarm.results import read_results
from epuck_swarm.runspec import RunSpec
from epuck_swarm.sweep import finished_ids, run_sweep
from epuck_swarm.trial import Trial

BOTH = """\
description = "determinism on both backends, faults and noise included"
runs = 2
steps = 40
record_every = 20
seed = 5

[factors]
algorithm = ["honey_bee", "naive"]
backend = ["continuous", "grid"]
size = [10]
density = [0.3]
swarm_density = [0.5]
"param.faults.destroy_fraction" = [0.4]
"param.faults.destroy_step" = [20]
"param.sensors.proximity_noise" = [0.05]
"param.physics.odometry_noise" = [0.05]
"""

#: Columns that may differ between identical runs: timing and where a run was executed.
VOLATILE = ("wall_seconds", "cpu_seconds", "worker")

#: How long killed-sweep workers may take to notice and exit (a bound for a loaded machine).
LIVENESS_SECONDS = 30.0


def _rows(out) -> pd.DataFrame:
    df = read_results(out).set_index("run_id").sort_index()
    return df[[c for c in df.columns if c not in VOLATILE]]


@pytest.mark.slow
def test_bit_identical_with_one_and_two_workers_on_both_backends(tmp_path):
    path = tmp_path / "both.toml"
    path.write_text(BOTH)
    design = load_design(path)
    one = run_sweep(design, tmp_path / "one", workers=1)
    two = run_sweep(design, tmp_path / "two", workers=2)
    assert one.ok == two.ok == 8 and two.mode == "processes"
    a, b = _rows(tmp_path / "one"), _rows(tmp_path / "two")
    assert set(a["backend"]) == {"continuous", "grid"}
    assert list(a.columns) == list(b.columns) and a.index.equals(b.index)
    for col in a.columns:  # exact equality, list columns (time series) included
        assert a[col].map(repr).tolist() == b[col].map(repr).tolist(), col
    destroyed = a["cfg.fault_log.destroyed_count"]
    assert (destroyed == 2).all()


CRASH = """\
description = "crash safety: enough runs to kill the sweep in the middle"
runs = 10
steps = 150
record_every = 50
seed = 9

[factors]
algorithm = ["naive"]
backend = ["grid", "continuous"]
size = [12]
density = [0.2]
swarm_density = [0.5]
"""


def _sweep_cmd(design, out):
    return [
        sys.executable,
        "-m",
        "epuck_swarm",
        "sweep",
        str(design),
        "--out",
        str(out),
        "--workers",
        "2",
        "--json",
    ]


@pytest.mark.slow
def test_sigkill_midway_then_rerun_gives_exactly_the_designs_rows(tmp_path):
    design_path = tmp_path / "crash.toml"
    design_path.write_text(CRASH)
    out = tmp_path / "out"
    design = load_design(design_path)
    planned = {r.run_id for r in design.runs_of()}
    proc = subprocess.Popen(
        _sweep_cmd(design_path, out),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 120
        while len(finished_ids(out)) < 3:
            assert proc.poll() is None, "the sweep ended before it could be killed"
            assert time.monotonic() < deadline, "no parts appeared"
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its workers (its own group)
        proc.wait()
    done_at_kill = finished_ids(out)
    assert 3 <= len(done_at_kill) < len(planned), "killed midway"
    rerun = subprocess.run(
        _sweep_cmd(design_path, out), capture_output=True, text=True, timeout=300
    )
    assert rerun.returncode == 0, rerun.stderr
    df = read_results(out)
    assert len(df) == len(planned) and set(df["run_id"]) == planned
    assert df["run_id"].is_unique
    assert not list(out.glob("**/.*.tmp"))
    assert finished_ids(out, "errors") == set()
    import json

    summary = json.loads(rerun.stdout)
    assert summary["skipped"] == len(done_at_kill)
    assert summary["executed"] == len(planned) - len(done_at_kill)


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["continuous", "grid"])
def test_same_seed_identical_in_another_process(backend):
    code = (
        "import json; from epuck_swarm.runspec import RunSpec; "
        "from epuck_swarm.trial import run_one; "
        f"r = run_one(RunSpec(algorithm='honey_bee', backend='{backend}', size=10, "
        "density=0.3, steps=60, record_every=20, params={'faults': {'destroy_fraction': "
        "0.3, 'destroy_step': 30, 'faulty_scout_fraction': 0.5}}), 7); "
        "print(json.dumps([r.series, r.delivered_P, r.delivered_NP, r.config['fault_log']]))"
    )
    outs = [
        subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, check=True
        ).stdout
        for _ in range(2)
    ]
    assert outs[0] == outs[1] and outs[0].strip()


# --------------------------------------------------------------------- item accounting
class _Thief:
    """An observer that breaks conservation at one step, as a buggy task rule would."""

    def __init__(self, at: int):
        self.at = at

    def start(self, trial):
        pass

    def after_step(self, trial):
        if trial.t == self.at:
            trial.backend.ledger.delivered[Kind.P] += 1

    def finish(self, trial):
        pass


@pytest.mark.parametrize("backend", ["grid", "continuous"])
def test_every_trial_checks_the_items_at_each_record_sample(backend):
    spec = RunSpec(backend=backend, size=12, steps=30, record_every=10)
    trial = Trial.build(spec, 0, observers=[_Thief(at=12)])
    with pytest.raises(AssertionError, match="item accounting broken for P"):
        trial.run()
    assert trial.t == 20  # caught at the first sample after the theft


def test_the_item_check_costs_under_one_percent():
    spec = RunSpec(backend="grid", size=200, density=0.5, swarm_density=0.25, steps=200)
    trial = Trial.build(spec, 0)
    # a ratio of this process's CPU times, which other jobs on the machine do not stretch
    t0 = time.process_time()
    for _ in range(50):
        trial.step()
    step = (time.process_time() - t0) / 50
    t0 = time.process_time()
    for _ in range(20):
        trial.check_items()
    check = (time.process_time() - t0) / 20
    assert check < 0.01 * spec.record_every * step, (check, step)


# --------------------------------------------------------------------- outputs
def _cli(*argv: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "epuck_swarm", *argv], capture_output=True, text=True, timeout=120
    )


@pytest.mark.parametrize("where", ["directory", "under_a_file"])
def test_run_out_checked_before_the_trial(tmp_path, where):
    target = tmp_path
    if where == "under_a_file":
        (tmp_path / "file").write_text("")
        target = tmp_path / "file" / "x.parquet"
    t0 = time.perf_counter()
    # a million steps would take minutes: the error comes before the trial
    out = _cli("run", "--size", "12", "--steps", "1000000", "--quiet", "--out", str(target))
    assert time.perf_counter() - t0 < 60
    assert out.returncode == 2 and out.stdout == ""
    err = out.stderr.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert err.startswith("epuck-swarm: error: --out:") and str(target) in err


def test_an_os_error_while_writing_is_one_line_and_exit_2(tmp_path):
    target = tmp_path / ("x" * 250 + ".parquet")  # a name the file system refuses
    out = _cli("run", "--size", "12", "--steps", "3", "--quiet", "--out", str(target))
    assert out.returncode == 2
    err = out.stderr.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert err.startswith("epuck-swarm: error: ") and "name too long" in err.lower()


@pytest.mark.slow
def test_the_stress_script_reports_a_bad_flag_on_one_line():
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "epuck_swarm.stress",
            "--algorithm",
            "king",
            "--size",
            "12",
            "--robots",
            "2",
            "--ticks",
            "7",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert out.stderr.strip().endswith("allowed: " + ", ".join(registry.names()))


# --------------------------------------------------------------------- worker processes
DYING = """\
description = "one run of four kills its worker"
runs = 4
steps = 20
record_every = 10
seed = 3

[factors]
algorithm = ["naive"]
backend = ["grid"]
size = [10]
"""


@pytest.mark.slow
def test_a_worker_that_dies_mid_run_fails_that_run_only(tmp_path):
    from tests.workers import die_on_second_run

    path = tmp_path / "dying.toml"
    path.write_text(DYING)
    design = load_design(path)
    summary = run_sweep(design, tmp_path / "out", workers=2, fn=die_on_second_run)
    assert (summary.ok, summary.failed) == (3, 1)
    runs = {r.run_id: r for r in design.runs_of()}
    (failed,) = finished_ids(tmp_path / "out", "errors")
    assert runs[failed].index == 1  # the run that killed its worker, not a bystander
    assert {runs[i].index for i in finished_ids(tmp_path / "out")} == {0, 2, 3}


LONG = CRASH.replace("steps = 150", "steps = 100000")


def _children(pid: int) -> set[int]:
    out = set()
    for stat in os.listdir("/proc"):
        if stat.isdigit():
            try:
                with open(f"/proc/{stat}/stat") as f:
                    fields = f.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.add(int(stat))
    return out


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.slow
@pytest.mark.skipif(not os.path.isdir("/proc"), reason="reads /proc (Linux)")
def test_workers_exit_soon_after_the_sweep_is_sigkilled(tmp_path):
    design_path = tmp_path / "long.toml"
    design_path.write_text(LONG)
    proc = subprocess.Popen(
        _sweep_cmd(design_path, tmp_path / "out"),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 60
        workers: set[int] = set()
        while len(workers) < 2:
            assert proc.poll() is None and time.monotonic() < deadline, "no workers started"
            time.sleep(0.2)
            workers = {
                c
                for c in _children(proc.pid)
                if b"spawn_main" in open(f"/proc/{c}/cmdline", "rb").read()
            }
        time.sleep(1.0)  # the workers are running trials now
        proc.kill()  # the sweep alone, not its process group
        proc.wait()
        # A liveness bound, not a speed bound: the workers must notice their parent is gone
        # and exit (they poll it), however loaded the machine (5 s failed at load 10-14).
        t0 = time.monotonic()
        while any(_alive(w) for w in workers) and time.monotonic() - t0 < LIVENESS_SECONDS:
            time.sleep(0.1)
        assert not any(_alive(w) for w in workers), "workers outlived the sweep"
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)  # whatever is left, so no test leaks it
        except ProcessLookupError:
            pass


# --------------------------------------------------------------------- the stress check
def test_the_stress_check_watches_every_tick():
    from epuck_swarm.stress import stress

    r = stress(robots=6, density=0.3, size=12, ticks=140, check_every=70)
    assert r["ticks"] == r["ticks_checked"] == 140
    assert r["escaped"] == r["tunnelled"] == 0
    # the sampled ticks are among the ticks checked: the per-tick worst is at least theirs
    assert r["worst_overlap_every_tick"] >= r["worst_penetration"] - 1e-12
    assert r["worst_overlap_every_tick"] < 0.05


def test_the_tick_check_measures_overlaps_escapes_and_tunnelling():
    from epuck_swarm.backends.continuous import ContinuousBackend
    from epuck_swarm.stress import TickCheck
    from tests.helpers import engine, hand_world, place

    b = ContinuousBackend(hand_world(12, {(6, 6): Kind.P}), engine(), 3, seed=0)
    place(b, 0, 3.5, 6.5, 0.0)
    place(b, 1, 4.3, 6.5, 0.0)  # 0.8 cells from robot 0: overlap 0.2 cells = 0.4 r
    place(b, 2, 6.5, 5.4, 0.0)  # 0.35 below the item's square: overlap 0.15 = 0.3 r
    check = TickCheck(b)
    check()
    assert check.worst == pytest.approx(0.4, abs=1e-6)
    assert (check.escaped, check.tunnelled, check.ticks) == (0, 0, 1)
    place(b, 2, 6.5, 6.4, 0.0)  # its centre inside the item's square
    check()
    assert check.tunnelled == 1


def test_the_stress_takes_engine_parameters():
    from epuck_swarm.stress import stress

    fine = stress(
        robots=4,
        density=0.2,
        size=10,
        ticks=70,
        check_every=70,
        params={"physics": {"substep_travel": 0.025}},
    )
    assert fine["substeps_per_tick"] == 14
    assert (
        stress(robots=4, density=0.2, size=10, ticks=70, check_every=70)["substeps_per_tick"] == 7
    )
