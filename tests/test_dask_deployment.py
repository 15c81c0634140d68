"""The Dask path deployed as on a cluster: a ``dask scheduler`` and two ``dask worker`` processes.

The commands are those of docs/sweeps.md ("On a cluster: Dask"), on 127.0.0.1 with free ports,
and the sweep is the ``epuck-swarm sweep ... --scheduler tcp://...`` command a user types. A
worker SIGKILLed mid-sweep must cost nothing (Dask runs its tasks again elsewhere, the sweep
stores each run once); a scheduler SIGKILLed mid-sweep must stop the command with one line and
a non-zero exit, and the same command against a new scheduler must resume. Rows are compared
with a serial sweep's on a few stable columns, read only through ``design_rows``.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pandas as pd
import pytest

import epuck_swarm
from epuck_swarm.design import load_design
from epuck_swarm.sweep import design_rows, finished_ids, run_sweep
from tests.helpers import require

pytestmark = pytest.mark.slow

distributed = require("distributed")

#: 2 algorithms x 6 runs of a small grid trial: about 0.6 s a run on an idle 2-core machine,
#: so that after 3 recorded runs some seconds of the sweep remain for a kill to land in, and
#: the whole file stays well under a minute.
DESIGN = """\
description = "the Dask deployment test"
runs = 6
steps = 1500
record_every = 300
seed = 5

[factors]
algorithm = ["naive", "honey_bee"]
backend = ["grid"]
size = [30]
density = [0.2]
ratio = [0.5]
swarm_density = [0.5]
"""
PLANNED = 12

#: The columns compared with the serial sweep (stable across changes of the results store).
COMPARED = ["run_id", "seed", "algorithm", "E_P", "E_NP", "delivered_P", "delivered_NP"]

#: Seconds allowed for a cluster to come up, a kill to be reached, and a sweep to end.
UP, KILL, SWEEP = 60.0, 60.0, 180.0

BIN = Path(sys.executable).parent

#: The commands of docs/sweeps.md, on this machine (no dashboards: their ports may be taken).
SCHEDULER = "scheduler --host 127.0.0.1 --port {port} --no-dashboard"
WORKER = "worker {address} --nworkers 1 --nthreads 1 --no-dashboard --local-directory"


def free_port() -> int:
    """A TCP port nothing listens on now (the kernel's pick for port 0)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def environment() -> dict[str, str]:
    """This process's environment, with the tested package's tree first on the path.

    The scheduler, the workers and the sweep command then import the same code as the test,
    whichever checkout the installed package points at.
    """
    root = str(Path(epuck_swarm.__file__).resolve().parents[1])
    path = os.environ.get("PYTHONPATH")
    return {**os.environ, "PYTHONPATH": root + (os.pathsep + path if path else "")}


class Deployment:
    """Processes started as a user starts them, each in its own process group."""

    def __init__(self, root: Path):
        self.root = root
        self.procs: list[subprocess.Popen] = []
        self.dask = require("dask", BIN / "dask")
        self.cli = require("epuck-swarm", BIN / "epuck-swarm")

    def start(self, *args: str | Path, log: str) -> subprocess.Popen:
        """Start a program in a new session (so that a kill reaches its children too)."""
        with open(self.root / f"{log}.log", "a") as out:
            proc = subprocess.Popen(
                [str(a) for a in args],
                stdout=out,
                stderr=subprocess.STDOUT,
                env=environment(),
                cwd=self.root,
                start_new_session=True,
            )
        self.procs.append(proc)
        return proc

    def cluster(
        self, workers: int = 2
    ) -> tuple[str, subprocess.Popen, dict[str, subprocess.Popen]]:
        """A scheduler on a free port and ``workers`` single-threaded workers, all up.

        Returns:
            The scheduler's address, its process, and each worker's process by the worker's
            address (a ``dask worker`` process is the nanny of the worker process).
        """
        port = free_port()
        address = f"tcp://127.0.0.1:{port}"
        scheduler = self.start(
            self.dask, *SCHEDULER.format(port=port).split(), log=f"scheduler-{port}"
        )
        nodes = [
            self.start(
                self.dask,
                *WORKER.format(address=address).split(),
                self.root / "dask-scratch",
                log=f"worker-{port}-{i}",
            )
            for i in range(workers)
        ]
        try:  # the client retries until the scheduler listens
            with distributed.Client(address, timeout=UP) as client:
                client.wait_for_workers(workers, timeout=UP)
                parents = client.run(os.getppid)  # each worker's nanny: a dask worker
        except (OSError, TimeoutError) as e:
            pytest.fail(f"the cluster was not up in {UP} s ({e}): see {self.root}/*.log")
        by_pid = {p.pid: p for p in nodes}
        return address, scheduler, {a: by_pid[pid] for a, pid in parents.items()}

    def sweep(self, design: Path, out: Path, address: str) -> subprocess.Popen:
        """``epuck-swarm sweep DESIGN --out DIR --scheduler ADDRESS --json``, started."""
        return subprocess.Popen(
            [self.cli, "sweep", design, "--out", out, "--scheduler", address, "--json"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=environment(),
            cwd=self.root,
            start_new_session=True,
        )

    def close(self) -> None:
        """SIGKILL every process group started, and reap them."""
        for proc in self.procs:
            kill(proc)


def kill(proc: subprocess.Popen) -> None:
    """SIGKILL a process's whole group (a ``dask worker`` is a nanny and its worker)."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait(timeout=10)


@pytest.fixture
def deployment(tmp_path) -> Iterator[Deployment]:
    """Starts processes for a test, and kills all of them whatever the outcome."""
    d = Deployment(tmp_path)
    try:
        yield d
    finally:
        d.close()


@pytest.fixture(scope="module")
def design_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("design") / "deploy.toml"
    path.write_text(DESIGN)
    return path


@pytest.fixture(scope="module")
def serial(design_file, tmp_path_factory) -> pd.DataFrame:
    """The rows of the design run serially, in this process (the reference)."""
    out = tmp_path_factory.mktemp("serial")
    summary = run_sweep(load_design(design_file), out, workers=1)
    assert summary.ok == PLANNED
    return rows(design_file, out)


def rows(design_file: Path, out: Path) -> pd.DataFrame:
    """The compared columns of the design's rows in ``out``, by run id."""
    df, _ = design_rows(load_design(design_file), out)
    return df[COMPARED].sort_values("run_id").reset_index(drop=True)


def stored(design_file: Path, out: Path) -> int:
    """How many of the design's runs ``out`` holds as finished now.

    The store's ledger (``finished_ids``): its batches and the journal of the batch being
    filled, so a run counts the moment the sweep has recorded it, not when its batch is
    written (a batch of this small design is written only when the sweep ends).
    """
    if not out.is_dir():
        return 0
    planned = {r.run_id for r in load_design(design_file).runs_of()}
    return len(finished_ids(out) & planned)


def when(
    condition: Callable[[], bool], sweep: subprocess.Popen, what: str, timeout: float = KILL
) -> None:
    """Wait until ``condition`` holds while ``sweep`` runs; fail (never hang) otherwise."""
    deadline = time.monotonic() + timeout
    while not condition():
        assert sweep.poll() is None, f"the sweep ended before {what}: {sweep.communicate()}"
        assert time.monotonic() < deadline, f"no {what} in {timeout} s"
        time.sleep(0.05)


def finish(sweep: subprocess.Popen) -> tuple[int, str, str]:
    """The sweep's exit code, stdout and stderr (killed after :data:`SWEEP` seconds)."""
    try:
        out, err = sweep.communicate(timeout=SWEEP)
    except subprocess.TimeoutExpired:
        kill(sweep)
        out, err = sweep.communicate()
        pytest.fail(f"the sweep did not end in {SWEEP} s: {err[-2000:]}")
    return sweep.returncode, out, err


def check_every_run_once(design_file: Path, out: Path, serial: pd.DataFrame) -> None:
    """Each planned run has exactly one row, equal to the serial sweep's; none failed."""
    got = rows(design_file, out)
    assert got["run_id"].is_unique and len(got) == PLANNED
    pd.testing.assert_frame_equal(got, serial)
    errors, _ = design_rows(load_design(design_file), out, kind="errors")
    assert errors.empty, errors.get("error")


def test_a_worker_killed_mid_sweep_costs_nothing(deployment, design_file, serial, tmp_path):
    address, _, workers = deployment.cluster(workers=2)
    victim = next(iter(workers))
    out = tmp_path / "sweep"
    sweep = deployment.sweep(design_file, out, address)
    with distributed.Client(address, timeout=10) as watcher:

        def busy() -> bool:  # some runs stored, and one on the victim now
            return stored(design_file, out) >= 3 and bool(watcher.processing([victim])[victim])

        when(busy, sweep, "3 stored runs and a run on the victim")
        kill(workers[victim])
        assert stored(design_file, out) < PLANNED, "the sweep finished before the kill"
    code, stdout, stderr = finish(sweep)
    assert code == 0, stderr[-2000:]
    summary = json.loads(stdout)
    assert summary["executed"] == summary["ok"] == PLANNED and summary["failed"] == 0  # none twice
    assert "Traceback" not in stderr
    check_every_run_once(design_file, out, serial)


def test_a_killed_scheduler_stops_the_sweep_and_a_new_one_resumes_it(
    deployment, design_file, serial, tmp_path
):
    address, scheduler, workers = deployment.cluster(workers=2)
    out = tmp_path / "sweep"
    sweep = deployment.sweep(design_file, out, address)
    when(lambda: stored(design_file, out) >= 3, sweep, "3 stored runs")
    kill(scheduler)
    code, _, stderr = finish(sweep)
    kept = stored(design_file, out)
    assert 3 <= kept < PLANNED
    assert code == 2 and "Traceback" not in stderr
    errors = [line for line in stderr.splitlines() if line.startswith("epuck-swarm: error:")]
    assert errors == [
        f"epuck-swarm: error: --scheduler {address}: the Dask scheduler went away mid-sweep "
        f"({kept} runs finished in this invocation are kept); start a scheduler and its "
        "workers and run the same command again to resume"
    ]
    assert design_rows(load_design(design_file), out, kind="errors")[0].empty  # none "failed"
    for worker in workers.values():
        kill(worker)

    address, _, _ = deployment.cluster(workers=2)
    again = deployment.sweep(design_file, out, address)
    code, stdout, stderr = finish(again)
    assert code == 0, stderr[-2000:]
    summary = json.loads(stdout)
    assert summary["skipped"] == kept and summary["executed"] == summary["ok"] == PLANNED - kept
    check_every_run_once(design_file, out, serial)
