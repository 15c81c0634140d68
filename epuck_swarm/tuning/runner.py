"""The tuning loop: Optuna asks, the sweep's executors run, each trial is told as it lands.

A study directory holds ``study.db`` (Optuna's SQLite storage: every trial, its parameters,
value and per-seed values), ``results/`` (one row per run, exactly as a sweep stores them,
each run named by a content hash of the configuration and the seed),
``study.source.toml`` and the outputs (:mod:`epuck_swarm.tuning.outputs`).

This process is the only writer. Runs go to :func:`epuck_swarm.sweep.executor` (this
process, a local pool, or Dask), which pulls them lazily from a generator that asks Optuna for
a new trial only when the executor has room for its runs, so the sampler sees every result
that has landed. A trial is told as soon as its last run lands; a run that is already in
``results/`` (a killed tuner's, or a trial that repeats a configuration) is read, not rerun.

Resuming: a trial left unfinished by an earlier invocation (killed mid-trial, or failed
because a run raised) is marked ``superseded`` and enqueued again with the same parameters,
so its finished runs are reused and only the missing ones run; one killed while Optuna was
still storing its sampled values (no run of it started) is superseded and asked afresh, so
no value of it is drawn from a sampler state the uninterrupted study never had. Trial k's
sampler is seeded from the study's seed and k, counting only trials that are not
superseded, so a serial study (``--workers 1``) is the same sequence of trials whether or
not it was interrupted.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

from ..design import Run
from ..errors import ConfigError
from ..files import write_text
from ..lock import hold
from ..results import read_results, refuse_legacy
from ..store import ResultStore
from ..sweep import LOCAL_DASK, default_workers, executor
from . import outputs
from .optuna_io import import_optuna, make_sampler
from .study import Study

STUDY_NAME = "tune"
DB = "study.db"
SOURCE = "study.source.toml"
#: The columns of a run's row that objectives read.
ROW_KEYS = ("E_P", "E_NP", "series.t", "series.E_P", "series.E_NP", "series.tau")


@dataclass
class Job:
    """A trial, or the defaults (``trial`` None), waiting for its runs.

    Attributes:
        trial: the Optuna trial, or None for the defaults.
        values: the tuned keys' values.
        runs: one run per seed, in seed order.
        rows: the landed runs' rows (only :data:`ROW_KEYS`), by run id.
        errors: messages of the runs that raised.
    """

    trial: Any
    values: dict[str, Any]
    runs: list[Run]
    rows: dict[str, dict] = field(default_factory=dict)
    errors: list[str] = field(default_factory=list)

    @property
    def complete(self) -> bool:
        """Every run has landed (or raised)."""
        return len(self.rows) + len(self.errors) == len(self.runs)


@dataclass(frozen=True)
class TuneSummary:
    """What one invocation of ``tune`` did, and where the study stands.

    Attributes:
        best: the best trial (number, value, params), or None if none finished.
        default_value: the objective at the defaults on the study's seeds (None if it failed).
        defaults: the tuned keys' default values.
        trials: the study's trials, superseded retries left out (number, state, value,
            params, per-seed values).
        complete: finished trials (state COMPLETE).
        failed_now: trials of this invocation that failed (a run raised).
        executed: runs executed now.
        cached: runs read from ``results/`` instead of run.
        wall_seconds: time spent in this invocation.
        mode: serial, processes or dask.
        workers: local worker count (None when a remote cluster decides).
        files: the outputs written.
        notes: things the user should know.
    """

    best: dict[str, Any] | None
    default_value: float | None
    defaults: dict[str, Any]
    trials: list[dict[str, Any]]
    complete: int
    failed_now: int
    executed: int
    cached: int
    wall_seconds: float
    mode: str
    workers: int | None
    files: dict[str, str]
    notes: tuple[str, ...] = ()


def _small(row: dict[str, Any]) -> dict[str, Any]:
    return {k: row[k] for k in ROW_KEYS}


def _finished_rows(out: Path) -> dict[str, dict[str, Any]]:
    """The :data:`ROW_KEYS` of every finished run in ``out``, by run id."""
    rows = read_results(out, columns=["run_id", *ROW_KEYS])
    if rows.empty:
        return {}
    records = rows.set_index("run_id").to_dict("index")
    return cast("dict[str, dict[str, Any]]", records)  # the column names are str


class Tuner:
    """One invocation of a study: resume, run until ``n_trials`` trials are done, write out.

    Args:
        study: the checked study.
        out: the study directory.
        n_trials: the trials the study should have finished (not the trials to add).
        workers: local processes (1: this process).
        scheduler: a Dask address, or ``local``.
        source: the study file (copied into ``out``, named in ``best.toml``).
        on_start: called with (n_trials, trials already done) before the first run.
        on_trial: called with a finished trial's summary and the best so far.
        on_default: called with the defaults' value when it is known.
        fn: the per-run function (the sweep's ``execute`` unless testing).
    """

    def __init__(
        self,
        study: Study,
        out: Path,
        n_trials: int,
        *,
        workers: int = 1,
        scheduler: str | None = None,
        source: Path | None = None,
        on_start: Callable[[int, int], None] | None = None,
        on_trial: Callable[[dict, dict | None], None] | None = None,
        on_default: Callable[[float | None], None] | None = None,
        fn: Callable[[Run], dict] | None = None,
    ):
        self.study, self.out, self.n_trials = study, Path(out), n_trials
        self.workers, self.scheduler, self.source = workers, scheduler, source
        self.on_start, self.on_trial, self.on_default = on_start, on_trial, on_default
        self.fn = fn
        self.optuna = import_optuna()
        self.ostudy: Any = None
        self.owners: dict[str, list[Job]] = {}
        self.executed = self.cached = self.failed_now = self.asked = self.k = self.told = 0
        self.todo = 0
        self.default_value: float | None = None
        self.best_value = -math.inf
        self.notes: list[str] = []
        self.store = ResultStore(self.out)
        self.finished: dict[str, dict[str, Any]] = {}

    # -- set-up ---------------------------------------------------------------------------

    def superseded(self) -> set[int]:
        """Numbers of the unfinished trials that were retried under a new number."""
        return set(self.ostudy.user_attrs.get("superseded", []))

    def _open_study(self) -> None:
        storage = f"sqlite:///{(self.out / DB).resolve()}"
        self.ostudy = self.optuna.create_study(
            study_name=STUDY_NAME, storage=storage, direction="maximize", load_if_exists=True
        )
        ident = self.study.identity()
        held = self.ostudy.user_attrs.get("identity")
        if held is None:
            self.ostudy.set_user_attr("identity", ident)
        elif held != ident:
            raise ConfigError(
                "--out",
                str(self.out),
                "a new directory, or the one of this "
                "study: it holds a study with other defaults, seeds, objective, "
                "sampler or [search] (their trials cannot be compared)",
            )

    def _resume(self) -> int:
        """Retry every unfinished trial of an earlier invocation; the trials already done."""
        state = self.optuna.trial.TrialState
        superseded = self.superseded()
        retried = []
        keys = {d.key for d in self.study.space}
        dropped = []
        for t in self.ostudy.get_trials(deepcopy=False):
            if t.number in superseded or t.state not in (state.RUNNING, state.FAIL):
                continue
            if t.state == state.RUNNING:  # we hold the lock: its tuner is dead
                self.ostudy.tell(t.number, state=state.FAIL)
            params = self._asked_params(t, keys)
            if params is None:
                # Killed while Optuna stored a sampled trial's values one by one: no run of
                # it started, and a retry would draw the missing values from a sampler
                # state the uninterrupted study never had. Dropped; its place is asked
                # afresh, with the same sampler seed.
                dropped.append(t.number)
                continue
            attrs = {
                "retry_of": t.number,
                **({"start": t.user_attrs["start"]} if "start" in t.user_attrs else {}),
            }
            self.ostudy.enqueue_trial(params, user_attrs=attrs)
            retried.append(t.number)
        if retried or dropped:
            self.ostudy.set_user_attr(
                "superseded", sorted(superseded | set(retried) | set(dropped))
            )
        if retried:
            self.notes.append(
                f"{len(retried)} unfinished trial(s) of an earlier invocation "
                "retried with the same parameters (finished runs reused)"
            )
        if dropped:
            self.notes.append(
                f"{len(dropped)} trial(s) killed before all their values were stored asked afresh"
            )
        if not self.ostudy.get_trials(deepcopy=False):
            start = self.study.start()
            if start is not None:
                self.ostudy.enqueue_trial(start, user_attrs={"start": "defaults"})
            else:
                self.notes.append(
                    "the defaults lie outside the search space: they are scored "
                    "for default_value but not tried as a trial"
                )
        done = 0
        superseded = self.superseded()
        for t in self.ostudy.get_trials(deepcopy=False):
            if t.number in superseded or t.state == state.WAITING:
                continue
            done += 1
            if t.state == state.COMPLETE:
                self.best_value = max(self.best_value, t.value)
        self.k = done
        return done

    @staticmethod
    def _asked_params(trial, keys: set[str]) -> dict[str, Any] | None:
        """All of an unfinished trial's values, or None if some were never stored.

        A trial whose values were fixed in advance (the defaults, or a retry) has them all
        in Optuna's own record of an enqueued trial, even if its tuner died while storing
        them.
        """
        for params in (trial.params, trial.system_attrs.get("fixed_params") or {}):
            if set(params) == keys:
                return dict(params)
        return None

    # -- the run stream ---------------------------------------------------------------------

    def _open(self, job: Job) -> Iterator[Run]:
        """The job's runs that must run; the others are attached or read from ``results/``."""
        need = []
        for run in job.runs:
            if run.run_id in self.owners:  # already in flight for another job
                self.owners[run.run_id].append(job)
                continue
            if run.run_id in self.finished:
                job.rows[run.run_id] = self.finished[run.run_id]
                self.cached += 1
            else:
                self.owners[run.run_id] = [job]
                need.append(run)
        if job.complete:
            self._finish(job)
        yield from need

    def _ask(self) -> Job:
        self.ostudy.sampler = make_sampler(self.study, self.k)
        self.k += 1
        self.asked += 1
        trial = self.ostudy.ask({d.key: d.distribution() for d in self.study.space})
        values = {d.key: trial.params[d.key] for d in self.study.space}
        trial.set_user_attr("config_id", self.study.configuration(values).config_id)
        return Job(trial, values, self.study.runs(values))

    def _runs(self) -> Iterator[Run]:
        defaults = self.study.defaults()
        yield from self._open(Job(None, defaults, self.study.runs(defaults)))
        while self.asked < self.todo:
            yield from self._open(self._ask())

    # -- results ----------------------------------------------------------------------------

    def _land(self, run: Run, row: dict[str, Any]) -> None:
        ok = self.store.add(row)
        if ok:
            self.finished[run.run_id] = _small(row)
        self.executed += 1
        for job in self.owners.pop(run.run_id, []):
            if ok:
                job.rows[run.run_id] = _small(row)
            else:
                job.errors.append(f"seed {run.seed}: {row.get('error')}")
            if job.complete:
                self._finish(job)

    def _finish(self, job: Job) -> None:
        objective = self.study.objective
        per_seed = [objective.value(job.rows[r.run_id]) for r in job.runs] if not job.errors else []
        value = math.fsum(per_seed) / len(per_seed) if per_seed else math.nan
        if job.trial is None:
            self.default_value = value if math.isfinite(value) else None
            self.ostudy.set_user_attr("default_value", self.default_value)
            self.ostudy.set_user_attr("default_values", per_seed)
            if job.errors:
                self.notes.append("the defaults failed: " + job.errors[0])
            if self.on_default:
                self.on_default(self.default_value)
            return
        t = job.trial
        self.told += 1
        t.set_user_attr("values", per_seed)
        if per_seed:
            for m in ("E_P", "E_NP"):
                t.set_user_attr(
                    m, math.fsum(float(job.rows[r.run_id][m]) for r in job.runs) / len(job.runs)
                )
        if job.errors or not math.isfinite(value):
            t.set_user_attr(
                "error",
                job.errors[0] if job.errors else "the objective is undefined (NaN) on some seed",
            )
            self.ostudy.tell(t, state=self.optuna.trial.TrialState.FAIL)
            self.failed_now += 1
            summary = {"number": t.number, "state": "FAIL", "value": None, "params": job.values}
        else:
            self.ostudy.tell(t, value)
            summary = {
                "number": t.number,
                "state": "COMPLETE",
                "value": value,
                "params": job.values,
            }
            if value > self.best_value:
                self.best_value = value
                self._write_best()
        outputs.write_trials(
            self.out, self.study, self.ostudy.get_trials(deepcopy=False), self.superseded()
        )
        if self.on_trial:
            self.on_trial(summary, self._best())

    # -- outputs ----------------------------------------------------------------------------

    def _best(self) -> dict[str, Any] | None:
        complete = self.ostudy.get_trials(
            deepcopy=False, states=(self.optuna.trial.TrialState.COMPLETE,)
        )
        if not complete:
            return None
        best = max(complete, key=lambda t: (t.value, -t.number))
        return {
            "number": best.number,
            "value": best.value,
            "params": {d.key: best.params[d.key] for d in self.study.space},
        }

    def _write_best(self) -> Path | None:
        best = self._best()
        if best is None:
            return None
        default = self.ostudy.user_attrs.get("default_value")
        text = outputs.best_toml(
            self.study,
            best["params"],
            number=best["number"],
            value=best["value"],
            default_value=default,
            source=self.source.name if self.source else "a study",
        )
        return outputs.write_scenario(self.out, outputs.BEST, text)

    def _trials(self) -> list[dict[str, Any]]:
        out, superseded = [], self.superseded()
        for t in self.ostudy.get_trials(deepcopy=False):
            if t.number in superseded:
                continue
            out.append(
                {
                    "number": t.number,
                    "state": t.state.name,
                    "value": t.value,
                    "params": dict(t.params),
                    "values": t.user_attrs.get("values"),
                    "E_P": t.user_attrs.get("E_P"),
                    "E_NP": t.user_attrs.get("E_NP"),
                    **({"start": t.user_attrs["start"]} if "start" in t.user_attrs else {}),
                }
            )
        return out

    # -- the invocation ---------------------------------------------------------------------

    def run(self) -> TuneSummary:
        """Resume the study, run it to ``n_trials`` done trials, write every output."""
        self.out.mkdir(parents=True, exist_ok=True)
        t0 = time.perf_counter()
        with hold(self.out, "tune"):
            if self.source is not None:
                write_text(self.out / SOURCE, Path(self.source).read_text(encoding="utf-8"))
            refuse_legacy(self.out)
            self.store.open()
            self.finished = _finished_rows(self.out)
            self._open_study()
            done = self._resume()
            self.todo = max(0, self.n_trials - done)
            if self.on_start:
                self.on_start(self.n_trials, done)
            workers = self.workers or default_workers()
            kw = {"fn": self.fn} if self.fn else {}
            mode, stream = executor(
                self._runs(),
                workers=workers,
                scheduler=self.scheduler,
                n_todo=(self.todo + 1) * len(self.study.seeds),
                tuning=True,
                **kw,
            )
            try:
                for run, row in stream:
                    self._land(run, row)
            finally:
                self.store.close()
            files = self._write_outputs()
        best = self._best()
        return TuneSummary(
            best=best,
            default_value=self.ostudy.user_attrs.get("default_value"),
            defaults=self.study.defaults(),
            trials=self._trials(),
            complete=sum(t["state"] == "COMPLETE" for t in self._trials()),
            failed_now=self.failed_now,
            executed=self.executed,
            cached=self.cached,
            wall_seconds=time.perf_counter() - t0,
            mode=mode,
            workers=None if self.scheduler and self.scheduler != LOCAL_DASK else workers,
            files=files,
            notes=tuple(self.notes),
        )

    def _write_outputs(self) -> dict[str, str]:
        files = {"storage": str(self.out / DB)}
        text = outputs.defaults_toml(
            self.study,
            self.ostudy.user_attrs.get("default_value"),
            self.source.name if self.source else "a study",
        )
        files["defaults"] = str(outputs.write_scenario(self.out, outputs.DEFAULTS, text))
        files["trials"] = str(
            outputs.write_trials(
                self.out, self.study, self.ostudy.get_trials(deepcopy=False), self.superseded()
            )
        )
        best = self._write_best()
        if best is None:
            return files
        files["best"] = str(best)
        history = self.out / outputs.HISTORY_PNG
        if self.told or not history.is_file():  # else no trial changed since they were drawn
            plots, notes = outputs.write_plots(
                self.out, self.ostudy, self.ostudy.user_attrs.get("default_value")
            )
            self.notes.extend(notes)
        for name in (outputs.HISTORY_PNG, outputs.IMPORTANCES_PNG):
            if (self.out / name).is_file():
                files[Path(name).stem] = str(self.out / name)
        return files
