"""Resumable sweeps: every planned run of a design, its rows in a batched results store.

The sweep directory holds ``design.toml`` (the canonical design, what ``report`` plans from),
``design.source.toml`` (the file as written) and ``results/`` (:mod:`epuck_swarm.store`:
summary rows in batches, each configuration once, per-run detail with ``--detail``, error
rows of the runs that raised). Run ids are content hashes, so running the same command
again skips every finished run, retries the failed ones, and never duplicates a row.

Workers receive only a :class:`~epuck_swarm.design.Run` (a configuration and a seed) and
build the trial themselves; only the result row travels back. The parent process is the
only writer: each row goes to the store's journal as it lands (so a killed sweep loses no
finished run) and into the dataset with its batch.
"""

from __future__ import annotations

import contextlib
import errno
import logging
import multiprocessing
import os
import shutil
import socket
import time
import traceback
from collections.abc import Callable, Hashable, Iterable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from . import checkpoint, files, lock, replicate
from . import store as results_store
from .design import FROM, Design, Run, load_design
from .errors import ConfigError
from .results import read_results, refuse_legacy, to_row
from .trial import Trial, run_one

#: Where a sweep's runs keep their in-run checkpoints (``sweep --checkpoint-every``).
CHECKPOINTS = "checkpoints"
#: ``--scheduler local`` starts a Dask LocalCluster on this machine instead of connecting.
LOCAL_DASK = "local"


def finished_ids(out: Path, kind: str = "summary") -> set[str]:
    """Run ids that finished in ``out`` (``kind`` summary) or failed and have not since (errors)."""
    return results_store.finished_ids(out, kind)


def identity(run: Run) -> dict[str, Any]:
    """The columns that tie a result row to its place in the design."""
    row: dict[str, Any] = {
        "run_id": run.run_id,
        "config_id": run.config.config_id,
        "run_index": run.index,
        "design_config": run.config.canonical(),
    }
    for key, value in run.config.values:
        row[f"factor.{key}"] = value
    return row


def design_rows(
    design: Design,
    out: Path | str,
    kind: str = "summary",
    columns: Sequence[str] | None = None,
) -> tuple[pd.DataFrame, int]:
    """The rows of ``out`` (summary or errors) that runs of ``design`` wrote, and how many not.

    A directory keeps the rows of an earlier design it held (their runs are skipped, not
    deleted, when a new design shares them), so every reader of a design's results filters
    by its run ids. ``columns`` as for :func:`~epuck_swarm.results.read_results`.
    """
    rows = read_results(out, kind=kind, columns=None if columns is None else ["run_id", *columns])
    if not len(rows) or "run_id" not in rows.columns:
        return rows, 0
    keep = rows["run_id"].isin({r.run_id for r in design.runs_of()})
    if keep.all():  # the usual case: no copy of a million rows
        return rows, 0
    return rows[keep].reset_index(drop=True), int((~keep).sum())


def execute(run: Run, checkpoint_every: int = 0, checkpoints: Path | None = None) -> dict[str, Any]:
    """Run one trial in a worker and return its row (an error row if it raised).

    Everything is built here from the configuration and the seed; nothing but this small
    task is shipped to the worker, and only a dict of plain values comes back. With
    ``checkpoint_every``, the trial writes checkpoints into ``checkpoints`` and starts from
    the newest one there, if a killed sweep left one (``resumed_from``: its step).
    ``cpu_seconds`` is the CPU time of this process over the run: what a core-hour counts,
    and, unlike ``wall_seconds``, hardly changed by other work on a shared machine.
    """
    worker = f"{socket.gethostname()}:{os.getpid()}"
    cpu = time.process_time()
    try:
        spec = run.config.spec()
        start = run.config.as_dict().get(FROM)
        if checkpoints is None and start is None:
            result = run_one(spec, run.seed)
            return to_row(
                result,
                **identity(run),
                status="ok",
                worker=worker,
                cpu_seconds=time.process_time() - cpu,
            )
        origin = checkpoint.load(start, FROM) if start else None
        seed = int(origin.header["seed"]) if origin else run.seed
        trial, resumed, every = (
            _start(spec, seed, checkpoints) if checkpoints else (None, 0, checkpoint_every)
        )
        if trial is None:
            every = checkpoint_every
            trial = checkpoint.restore(origin, spec=spec) if origin else Trial.build(spec, seed)
        result = trial.run(checkpoint_every=every, checkpoints=checkpoints)
        row = to_row(
            result,
            **identity(run),
            status="ok",
            worker=worker,
            cpu_seconds=time.process_time() - cpu,
        )
        return {**row, "resumed_from": resumed} if checkpoints else row
    except Exception as e:  # noqa: BLE001  (any failure of one run is recorded, not fatal)
        return error_row(run, e, traceback.format_exc(), worker)


def _start(spec: Any, seed: int, directory: Path) -> tuple[Any, int, int]:
    """The trial rebuilt from the newest readable checkpoint of this run, its step, its cadence.

    The run goes on at the cadence its checkpoint was written at, so that it rebuilds at the
    same steps as the run it resumes (a sweep restarted with another ``--checkpoint-every``
    changes only the runs it starts afresh).
    """
    path = checkpoint.latest(directory)
    if path is None:
        return None, 0, 0
    try:
        ck = checkpoint.load(path)
    except ConfigError:  # a checkpoint the sweep cannot use: the run starts again
        return None, 0, 0
    if ck.header["spec"] != checkpoint.spec_fields(spec) or ck.header["seed"] != seed:
        return None, 0, 0
    return checkpoint.restore(ck), ck.t, ck.every


@dataclass(frozen=True)
class Checkpointed:
    """:func:`execute` with in-run checkpoints under ``root/<run id>/`` (picklable)."""

    every: int
    root: str

    def __call__(self, run: Run) -> dict[str, Any]:
        """Run ``run``, checkpointing it under its own directory."""
        return execute(run, self.every, Path(self.root) / run.run_id)


def error_row(run: Run, error: BaseException, tb: str = "", worker: str = "") -> dict[str, Any]:
    """The row recorded for a run that raised."""
    message = (
        f"{type(error).__name__}: {error}".splitlines()[0] if str(error) else type(error).__name__
    )
    return {
        **identity(run),
        "seed": run.seed,
        "status": "error",
        "error": message,
        "traceback": tb,
        "worker": worker,
    }


def run_cost(cfg) -> float:
    """A configuration's relative cost: its robots, c x Lambda (what orders the runs)."""
    v = cfg.as_dict()
    return float(v.get("size", 50)) * float(v.get("swarm_density", 0.5))


def schedule(design: Design, done: set[str]) -> tuple[int, int, Iterator[Run]]:
    """Planned and finished counts, and the runs still to do, costliest first.

    Costliest (robots = c x Lambda) first, so that no long run is left to finish alone at
    the end; the order never changes a result. Runs are generated lazily: the full design
    has 3.6 million of them.
    """
    configs = sorted(design.configurations(), key=run_cost, reverse=True)
    finished = sum(r.run_id in done for r in design.runs_of(configs)) if done else 0
    todo = (r for r in design.runs_of(configs) if r.run_id not in done)
    return len(configs) * design.runs, finished, todo


def _serial(runs: Iterable[Run], fn: Callable[[Run], dict]) -> Iterator[tuple[Run, dict]]:
    for run in runs:
        yield run, fn(run)


#: Seconds between a worker's checks that the sweep process that started it is alive.
PARENT_POLL_SECONDS = 0.5


def _watch_parent(parent: int) -> None:
    """A worker's initializer: exit as soon as the sweep process that started it is gone.

    A SIGKILLed sweep cannot stop its pool, and its workers would run on (orphans adopted
    by init) until their queue ran dry. A daemon thread polls the parent's pid: when the
    worker has been re-parented, it ends the process at once, run or no run.
    """
    import threading

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(PARENT_POLL_SECONDS)
        os._exit(1)

    threading.Thread(target=watch, name="watch-parent", daemon=True).start()


def _executor(workers: int, ctx) -> ProcessPoolExecutor:
    return ProcessPoolExecutor(
        max_workers=workers, mp_context=ctx, initializer=_watch_parent, initargs=(os.getpid(),)
    )


def _isolated(run: Run, fn: Callable[[Run], dict], ctx) -> tuple[Run, dict]:
    """Run one task alone in a fresh one-worker pool: if that worker dies, this run did it."""
    with _executor(1, ctx) as pool:
        try:
            return run, pool.submit(fn, run).result()
        except BrokenProcessPool as e:
            return run, error_row(run, e, traceback.format_exc())
        except Exception as e:  # noqa: BLE001
            return run, error_row(run, e, traceback.format_exc())


def _pool(
    runs: Iterable[Run], fn: Callable[[Run], dict], workers: int
) -> Iterator[tuple[Run, dict]]:
    """A spawn-context process pool with a bounded number of runs in flight.

    A worker that dies mid-run (a crash in C code, ``os._exit``, the OOM killer) breaks
    the whole pool and every run in flight with it, and which run killed it is unknown. So
    those runs are run again one by one, each in a pool of its own: the one whose worker
    dies is recorded as failed, the others finish, and the sweep goes on in a new pool.
    """
    pending = iter(runs)
    ctx = multiprocessing.get_context("spawn")
    with _executor(workers, ctx) as pool:
        inflight = {}
        for run in pending:
            inflight[pool.submit(fn, run)] = run
            if len(inflight) >= 2 * workers:
                break
        while inflight:
            done, _ = wait(inflight, return_when=FIRST_COMPLETED)
            for fut in done:
                run = inflight.pop(fut)
                try:
                    row = fut.result()
                except BrokenProcessPool:
                    suspects = [run]
                    for f in list(inflight):
                        other = inflight.pop(f)
                        if f.done() and not isinstance(f.exception(), BrokenProcessPool):
                            exc = f.exception()
                            yield other, (f.result() if exc is None else error_row(other, exc))
                        else:
                            suspects.append(other)
                    for suspect in suspects:
                        yield _isolated(suspect, fn, ctx)
                    yield from _pool(pending, fn, workers)
                    return
                except Exception as e:  # noqa: BLE001
                    row = error_row(run, e, traceback.format_exc())
                yield run, row
                # Fill the window again: a pull after a row may bring several runs (an
                # adaptive cell's next look) or none, while the runs in flight decide.
                while len(inflight) < 2 * workers:
                    nxt = next(pending, None)
                    if nxt is None:
                        break
                    inflight[pool.submit(fn, nxt)] = nxt


class SchedulerLost(ConnectionError):
    """The Dask scheduler went away mid-sweep (killed, its job ended, the network dropped).

    Not a failure of the runs in flight: Dask cancels all of them at once, so recording
    them as failed would fill ``errors/`` with runs that never ran wrong (and, once the
    cancelled window was refilled, with every run left). The sweep stops instead; the
    parts already written are kept, and the same command against a new scheduler resumes.
    An ``OSError``, so the command line prints it as one line (exit code 2).
    """

    def __init__(self, address: str, stored: int):
        super().__init__(
            errno.ECONNRESET,
            f"--scheduler {address}: the Dask scheduler went away mid-sweep ({stored} runs "
            "finished in this invocation are kept); start a scheduler and its workers and "
            "run the same command again to resume",
        )


def _dask(
    runs: Iterable[Run],
    fn: Callable[[Run], dict],
    address: str,
    workers: int,
    per_thread: int = 4,
    least: int = 64,
) -> Iterator[tuple[Run, dict]]:
    """Runs on a Dask cluster (or a LocalCluster for ``local``).

    ``per_thread`` runs per worker thread are in flight (at least ``least``), re-read every
    few seconds so that a cluster that scales up is used, and the 3.6-million-run design is
    never submitted at once. A tuner, whose next runs depend on the results, keeps one per
    thread.

    A worker that dies under a run is Dask's to handle: the scheduler runs the task again
    elsewhere (``distributed.scheduler.allowed-failures``, 3 by default; after that the
    run is recorded as failed with ``KilledWorker``), and a result lost with its worker
    before the parent fetched it is computed again. Each future is yielded once, so each
    run is stored once. A lost scheduler raises :class:`SchedulerLost`.
    """
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:  # pragma: no cover - the dist extra is missing
        raise ConfigError(
            "--scheduler",
            address,
            "an address, after installing the dist extra: pip install 'epuck-swarm[dist]'",
        ) from None
    cluster = None
    if address == LOCAL_DASK:
        cluster = LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
        )
        client = Client(cluster)
    else:
        try:  # a malformed address is a ValueError, an unreachable one an OSError (30 s)
            client = Client(address)
        except (OSError, ValueError) as e:
            reason = str(e).splitlines()[0] if str(e) else type(e).__name__
            raise ConfigError(
                "--scheduler",
                address,
                f"the address of a running Dask scheduler, tcp://HOST:PORT, or "
                f"'{LOCAL_DASK}' ({reason})",
            ) from None
    lost = False
    try:
        pending = iter(runs)
        owner: dict[Hashable, Run] = {}  # by Dask key
        ac = as_completed()
        checked, window, stored = 0.0, least, 0

        def top_up() -> None:
            nonlocal checked, window
            if time.monotonic() - checked > 5.0 and client.status == "running":
                with contextlib.suppress(OSError):  # gone: the cancelled runs say so next
                    window = max(least, per_thread * sum(client.nthreads().values()))
                checked = time.monotonic()
            while len(owner) < window:
                run = next(pending, None)
                if run is None:
                    return
                fut = client.submit(fn, run, pure=False)
                owner[fut.key] = run
                ac.add(fut)

        top_up()
        for fut in ac:
            run = owner.pop(fut.key)
            try:
                row = fut.result()
            except Exception as e:  # noqa: BLE001  (KilledWorker: a run under which workers died)
                if _disconnected(client, fut, e):
                    lost = True
                    raise SchedulerLost(address, stored) from None
                row = error_row(run, e, traceback.format_exc())
            fut.release()
            yield run, row
            stored += 1
            top_up()
    finally:
        # Closing a client that lost its scheduler cancels its reconnection attempt, which
        # Dask logs with a traceback: not news to a user who is told the scheduler went.
        with _quiet(DASK_LOGGERS if lost else ()):
            client.close()
            if cluster is not None:
                cluster.close()


def _disconnected(client: Any, fut: Any, error: BaseException | None = None) -> bool:
    """Whether fetching a run's row failed because the scheduler went away.

    The client cancels every future when it loses the scheduler and tries to reconnect
    (status ``connecting``), so either says so. Anything else is the run's: ``KilledWorker``
    (workers died under it), or what a per-run function other than :func:`execute` raised
    (:func:`execute` returns an error row instead). An ``OSError`` (distributed's
    ``CommClosedError``) while fetching the row is the connection's too: the scheduler can
    die during the fetch, before the client has noticed.
    """
    if isinstance(error, OSError):
        return True
    return bool(fut.cancelled()) or client.status != "running"


#: The loggers of a Dask client that report its own lost connection.
DASK_LOGGERS = ("distributed.client", "distributed.utils", "distributed.core")


@contextlib.contextmanager
def _quiet(names: Iterable[str]) -> Iterator[None]:
    """Only critical records from the loggers ``names`` while inside (levels restored)."""
    loggers = [logging.getLogger(name) for name in names]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        for lg, level in zip(loggers, levels, strict=True):
            lg.setLevel(level)


@dataclass(frozen=True)
class SweepSummary:
    """What one invocation of a sweep did.

    Attributes:
        planned: runs in the design.
        skipped: runs already finished before this invocation.
        executed: runs executed now.
        ok: runs of this invocation that finished.
        failed: runs of this invocation that raised (recorded in ``results/errors/``).
        wall_seconds: time spent executing (set-up of the workers included).
        mode: serial, processes or dask.
        workers: local worker count (None when a remote cluster decides).
        notes: things the user should know (a replaced design, for instance).
        store_seconds: time this process spent recording rows (journal and batch files),
            the sweep's bookkeeping.
        batches: batch files written.
    """

    planned: int
    skipped: int
    executed: int
    ok: int
    failed: int
    wall_seconds: float
    mode: str
    workers: int | None
    notes: tuple[str, ...] = field(default_factory=tuple)
    store_seconds: float = 0.0
    batches: int = 0


def replicate_note(plan: replicate.Plan) -> str:
    """What an adaptive sweep's counts came to, for its summary."""
    rule = plan.rule
    text = (
        f"adaptive replication ({rule.describe()}): {plan.needed()} runs in "
        f"{plan.n_cells()} cells, at most {plan.bound()}"
    )
    if plan.undecided():
        text += (
            f"; {plan.undecided()} cells undecided (a failed run holds them: run the same "
            "command again)"
        )
    return text


def default_workers() -> int:
    """The CPUs this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def prepare(design: Design, out: Path, source: Path | None = None) -> list[str]:
    """Create ``out`` and copy the design into it; notes if it held a different design."""
    out = Path(out)
    refuse_legacy(out)
    out.mkdir(parents=True, exist_ok=True)
    notes = []
    copy = out / "design.toml"
    if copy.is_file() and load_design(copy) != design:
        notes.append(
            f"{out} held a different design; it is replaced (finished runs that the "
            "new design shares are kept and skipped)"
        )
    files.write_text(
        copy,
        "# The design of this sweep, canonical form (written by epuck-swarm "
        "sweep).\n" + design.to_toml(),
    )
    if source is not None:
        files.write_text(out / "design.source.toml", Path(source).read_text(encoding="utf-8"))
    return notes


def executor(
    runs: Iterable[Run],
    *,
    workers: int,
    scheduler: str | None = None,
    n_todo: int | None = None,
    fn: Callable[[Run], dict] = execute,
    tuning: bool = False,
) -> tuple[str, Iterator[tuple[Run, dict]]]:
    """Where the runs go: this process, a local process pool, or a Dask cluster.

    Args:
        runs: the runs, pulled lazily (a tuner's generator asks for new trials as it is
            pulled, so nothing here may read ahead more than the runs in flight).
        workers: local processes; 1 runs in this process.
        scheduler: a Dask scheduler address, or ``local`` for a LocalCluster of ``workers``.
        n_todo: an upper bound on the number of runs (no more processes than runs).
        fn: the per-run function (picklable, top-level).
        tuning: keep only one run per Dask worker thread in flight (see :func:`_dask`).

    Returns:
        The mode (serial, processes or dask) and the ``(run, row)`` pairs as they finish.
    """
    if scheduler:
        window = {"per_thread": 1, "least": 1} if tuning else {}
        return "dask", _dask(runs, fn, scheduler, workers, **window)
    if workers == 1 or (n_todo is not None and n_todo <= 1):
        return "serial", _serial(runs, fn)
    return "processes", _pool(runs, fn, workers if n_todo is None else min(workers, n_todo))


def run_sweep(
    design: Design,
    out: str | os.PathLike,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    source: Path | None = None,
    on_result: Callable[[Run, dict], None] | None = None,
    on_start: Callable[[int, int], None] | None = None,
    on_plan: Callable[[int], None] | None = None,
    fn: Callable[[Run], dict] = execute,
    checkpoint_every: int = 0,
    detail: bool | None = None,
    batch_rows: int = results_store.BATCH_ROWS,
    batch_seconds: float = results_store.BATCH_SECONDS,
    command: str = "sweep",
) -> SweepSummary:
    """Run every unfinished run of ``design``, recording each row as soon as it lands.

    The sweep holds ``out``'s lock (:mod:`epuck_swarm.lock`) while it runs: a second sweep,
    ``compare`` or ``tune`` on the same directory is refused at once, naming this one.

    Args:
        design: the design (already checked).
        out: the sweep directory.
        workers: local processes (default: the usable CPUs); 1 runs in this process.
        scheduler: a Dask scheduler address, or ``local`` for a LocalCluster of ``workers``.
        source: the design file, copied verbatim beside the canonical copy.
        on_result: called after each row is recorded (progress bars).
        on_start: called with (planned, already finished) before the first run; with
            ``[replicate]``, planned is the most runs the design can need.
        on_plan: with ``[replicate]``, called with that bound whenever a cell's count is
            decided and lowers it (progress bars).
        fn: the per-run function (picklable, top-level); :func:`execute` unless testing.
        checkpoint_every: each run writes a checkpoint every this many steps under
            ``out/checkpoints/<run id>/`` and a restarted sweep resumes an unfinished run
            from its newest one; a finished run's checkpoints are deleted once its row is
            recorded. 0: none.
        detail: also store each run's stuck map and pickup events (``results/detail/``);
            None: as the design's ``detail`` key says.
        batch_rows: rows per batch file of the store.
        batch_seconds: a batch is written when its first row is this old.
        command: what holds the directory's lock, for a second writer's refusal.
    """
    out = Path(out)
    refuse_legacy(out)
    with lock.hold(out, command):
        return _run_sweep(
            design,
            out,
            workers=workers,
            scheduler=scheduler,
            source=source,
            on_result=on_result,
            on_start=on_start,
            on_plan=on_plan,
            fn=fn,
            checkpoint_every=checkpoint_every,
            detail=detail,
            batch_rows=batch_rows,
            batch_seconds=batch_seconds,
        )


def _run_sweep(
    design: Design,
    out: Path,
    *,
    workers: int | None,
    scheduler: str | None,
    source: Path | None,
    on_result: Callable[[Run, dict], None] | None,
    on_start: Callable[[int, int], None] | None,
    on_plan: Callable[[int], None] | None,
    fn: Callable[[Run], dict],
    checkpoint_every: int,
    detail: bool | None,
    batch_rows: int,
    batch_seconds: float,
) -> SweepSummary:
    """:func:`run_sweep`, its lock held."""
    if checkpoint_every:
        fn = Checkpointed(checkpoint_every, str(out / CHECKPOINTS))
    notes = prepare(design, out, source)
    store = results_store.ResultStore(
        out,
        detail=design.detail if detail is None else detail,
        batch_rows=batch_rows,
        batch_seconds=batch_seconds,
    )
    store.open()
    plan = None
    if design.replicate is not None:  # the runs come as the cells' counts ask for them
        found = replicate.finished_values(out, design.replicate.measure)
        plan = replicate.Plan(design, found, run_cost)
        planned, skipped, runs = plan.bound(), plan.finished, iter(plan)
    else:
        planned, skipped, runs = schedule(design, store.ok)
    n_todo = planned - skipped
    if on_start:
        on_start(planned, skipped)
    workers = workers or default_workers()
    t0 = time.perf_counter()
    mode, stream = executor(runs, workers=workers, scheduler=scheduler, n_todo=n_todo, fn=fn)
    ok = failed = 0
    storing = 0.0
    try:
        for run, row in stream:
            t = time.perf_counter()
            done = store.add(row)
            storing += time.perf_counter() - t
            if done:
                ok += 1
                if checkpoint_every:
                    shutil.rmtree(out / CHECKPOINTS / str(row["run_id"]), ignore_errors=True)
            else:
                failed += 1
            if plan is not None:
                plan.land(run, row)
                if on_plan and plan.bound() < planned:
                    planned = plan.bound()
                    on_plan(planned)
            if on_result:
                on_result(run, row)
    finally:
        t = time.perf_counter()
        store.close()
        storing += time.perf_counter() - t
    if plan is not None:
        planned = plan.needed()
        notes.append(replicate_note(plan))
    return SweepSummary(
        planned=planned,
        skipped=skipped,
        executed=ok + failed,
        ok=ok,
        failed=failed,
        wall_seconds=time.perf_counter() - t0,
        mode=mode,
        workers=None if scheduler and scheduler != LOCAL_DASK else workers,
        notes=tuple(notes),
        store_seconds=storing,
        batches=store.batches_written,
    )
