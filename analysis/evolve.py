"""Evolve a forager: CMA-ES on the weights of a small network every robot of the swarm shares.

``python -m epuck_swarm.analysis.evolve --out DIR`` evolves the weights of a
:class:`~epuck_swarm.policy.Network` (inputs: the robot's senses, encoded as the learning
environments encode them; outputs: wheel speeds, grip and release, or with ``--action
heading`` a heading, speed, avoidance, grip and release) with CMA-ES (the ``cmaes`` package,
the engine of Optuna's CMA-ES sampler). Every candidate is run as the ``evolved`` controller
on each training seed of one training world, through the sweep's executors
(:func:`epuck_swarm.sweep.executor`: this process, a local process pool, or Dask), and its
fitness is the mean over the seeds of

    w_P x (delivered P + pickup_credit x P carried at the end)
    + w_NP x (delivered NP + pickup_credit x NP carried at the end),

the carried terms a small credit for items gripped but not yet home, which gives the first
generations, that deliver almost nothing, a slope to climb; weighted as deliveries are, so an
item type the fitness does not pay for (``--weight-np 0``) earns no credit either.

``DIR`` holds ``evolve.json`` (the settings), ``evaluations.jsonl`` (one line per candidate
and seed, appended as each lands), ``history.json`` (per generation: fitness quantiles,
step size, evaluations, core-seconds), ``best.npz``/``best.json`` (the best candidate so far),
``mean.npz``/``mean.json`` (the search distribution's mean) and ``curve.png``. Resuming
(the same command again, or with more ``--generations``): CMA-ES is deterministic given its
seed and the fitness values, so the strategy is rebuilt by replaying the journal's fitness
values generation by generation (no state is pickled), and only the evaluations missing
from the journal run. A journal written with other settings is refused.
"""

from __future__ import annotations

import argparse
import hashlib
import io
import json
import math
import os
import sys
import time
from collections.abc import Iterator, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from epuck_swarm import files
from epuck_swarm.design import Run, configuration_of
from epuck_swarm.errors import ConfigError
from epuck_swarm.observation import BLOCKS, Encoding, max_wheel_speed
from epuck_swarm.policy import Network, genome_size
from epuck_swarm.runspec import RunSpec

SETTINGS = "evolve.json"
JOURNAL = "evaluations.jsonl"
HISTORY = "history.json"
CANDIDATES = "candidates"
#: The senses the evolved forager sees by default: the distance sensors, the nearest P and
#: the nearest NP item in view, the gripper, the beacon of the carried item's sink and what
#: it carries (24 inputs). The full observation (175 inputs) would make the network seven
#: times larger and CMA-ES, whose cost in evaluations grows with the dimension, that much
#: slower.
FORAGER_BLOCKS = ("proximity", "items", "loadable", "home", "carrying")


@dataclass(frozen=True)
class Settings:
    """One evolution: the training world, the network and the search.

    Attributes:
        backend: where candidates run (``wheels`` networks: continuous only).
        distribution: the training world's item distribution.
        size: its Lambda (cells).
        density: its p.
        ratio: its r.
        tau: tau(0) (the item types the controllers are given; the network ignores them).
        swarm_density: c.
        steps: the trial length (source steps).
        seeds: the training seeds (world and swarm).
        action: the network's output form, ``wheels`` or ``heading``.
        hidden: the hidden layers' sizes.
        blocks: the observation blocks the network sees.
        camera_slots: camera detections it sees.
        population: candidates per generation (CMA-ES lambda).
        sigma: the initial step size.
        init: a network file (``NAME.npz``) whose weights are the search's starting mean,
            e.g. the best of an earlier evolution, to go on from it with a smaller step
            size; empty: the weights start at 0. Its encoding, action form and layers
            must be these settings'.
        seed: CMA-ES's seed.
        weight_P: fitness per delivered P item.
        weight_NP: fitness per delivered NP item.
        pickup_credit: fitness per item carried at the end, as a fraction of its kind's
            delivery weight.
    """

    backend: str = "continuous"
    distribution: str = "uniform"
    size: int = 20
    density: float = 0.2
    ratio: float = 0.5
    tau: float = 0.5
    swarm_density: float = 0.5
    steps: int = 400
    seeds: tuple[int, ...] = (0, 1, 2)
    action: str = "heading"
    hidden: tuple[int, ...] = (4,)
    blocks: tuple[str, ...] = FORAGER_BLOCKS
    camera_slots: int = 2
    population: int = 16
    sigma: float = 0.5
    init: str = ""
    seed: int = 0
    weight_P: float = 1.0
    weight_NP: float = 1.0
    pickup_credit: float = 0.2

    def spec(self, weights: str, algorithm: str = "evolved") -> RunSpec:
        """The run of one candidate (its network file ``weights``) on the training world."""
        params = {"evolved": {"weights": weights}} if algorithm == "evolved" else {}
        return RunSpec(
            algorithm=algorithm,
            backend=self.backend,
            distribution=self.distribution,
            size=self.size,
            density=self.density,
            ratio=self.ratio,
            tau=self.tau,
            swarm_density=self.swarm_density,
            steps=self.steps,
            record_every=min(200, self.steps),
            params=params,
        )

    def start(self) -> np.ndarray:
        """The search's starting mean: zeros, or the weights of the ``init`` network."""
        if not self.init:
            return np.zeros(self.dimension)
        net = Network.load(self.init, "--init")
        want = (self.encoding(), self.action, self.hidden)
        if (net.encoding, net.form, net.hidden) != want:
            raise ConfigError(
                "--init",
                self.init,
                f"a network of these settings' encoding, --action {self.action} and "
                f"--hidden {','.join(map(str, self.hidden))}",
            )
        return net.genome()

    def encoding(self) -> Encoding:
        """The network's input encoding, on the training run's scales."""
        engine = RunSpec(backend=self.backend, size=self.size).engine()
        return Encoding.of(engine, blocks=self.blocks, camera_slots=self.camera_slots)

    def max_wheel(self) -> float:
        """The wheels' limit (rad/s) the outputs are scaled to."""
        return max_wheel_speed(RunSpec(backend=self.backend).engine())

    @property
    def dimension(self) -> int:
        """Weights to evolve."""
        return genome_size(self.encoding(), self.action, self.hidden)

    def as_json(self) -> dict[str, Any]:
        """The settings as JSON values."""
        out = asdict(self)
        for k in ("seeds", "hidden", "blocks"):
            out[k] = list(out[k])
        if not self.init:  # as evolutions written before --init existed
            del out["init"]
        return out

    def check(self) -> None:
        """Refuse settings that cannot run (ConfigError naming the flag)."""
        if self.population < 2:
            raise ConfigError("--population", self.population, "an integer >= 2")
        if not self.seeds:
            raise ConfigError("--seeds", "", "at least one seed")
        if not self.sigma > 0:
            raise ConfigError("--sigma", self.sigma, "a number > 0")
        self.start()
        if any(h < 1 for h in self.hidden):
            raise ConfigError("--hidden", ",".join(map(str, self.hidden)), "sizes >= 1")
        if self.action == "wheels" and self.backend != "continuous":
            raise ConfigError(
                "--backend", self.backend, "continuous with --action wheels (use --action heading)"
            )
        self.spec("", algorithm="naive")  # the world and run fields, checked by RunSpec
        self.encoding()


@dataclass
class Evaluation:
    """One candidate on one seed, as the journal holds it."""

    generation: int
    candidate: int
    seed: int
    genome: str  # the candidate's hash: a replay must ask for the same candidates
    fitness: float
    delivered_P: int
    delivered_NP: int
    carried: int
    E_P: float
    E_NP: float
    seconds: float
    carried_P: int = 0  # of ``carried``, the P items (older journals: 0; fitness as recorded)
    carried_NP: int = 0


def genome_hash(x: np.ndarray) -> str:
    """A short hash of a candidate's weights (exact float64 bytes)."""
    return hashlib.sha256(np.ascontiguousarray(x, dtype=np.float64).tobytes()).hexdigest()[:16]


def evaluate(run: Run) -> dict[str, Any]:
    """Run one candidate on one seed in a worker; the row the evolution needs.

    Picklable and top-level, so that :func:`epuck_swarm.sweep.executor` can send it to a
    process pool or Dask. The fitness terms' weights travel in the run's configuration as
    the ``evolve.*`` values of its label, so only counts come back.
    """
    from epuck_swarm.contract import ITEM_KINDS, Kind
    from epuck_swarm.trial import Trial

    t0 = time.perf_counter()
    try:
        trial = Trial.build(run.config.spec(), run.seed)
        result = trial.run()
        carried = trial.backend.ledger.carried
        return {
            "run_id": run.run_id,
            "status": "ok",
            "delivered_P": result.delivered_P,
            "delivered_NP": result.delivered_NP,
            "carried": int(sum(carried[k] for k in ITEM_KINDS)),
            "carried_P": int(carried[Kind.P]),
            "carried_NP": int(carried[Kind.NP]),
            "E_P": result.E_P,
            "E_NP": result.E_NP,
            "seconds": time.perf_counter() - t0,
        }
    except Exception as e:  # noqa: BLE001  (recorded; the evolution stops and says why)
        return {"run_id": run.run_id, "status": "error", "error": f"{type(e).__name__}: {e}"}


@dataclass
class Evolution:
    """An evolution directory: its settings, journal and outputs.

    Args:
        out: the directory.
        settings: what to evolve.
    """

    out: Path
    settings: Settings
    done: dict[tuple[int, int, int], Evaluation] = field(default_factory=dict)

    def open(self) -> list[str]:
        """Create the directory or check it holds this evolution; read the journal."""
        notes = []
        self.out.mkdir(parents=True, exist_ok=True)
        path = self.out / SETTINGS
        mine = self.settings.as_json()
        if path.is_file():
            theirs = json.loads(path.read_text(encoding="utf-8"))
            if theirs != mine:
                diff = sorted(k for k in mine if theirs.get(k) != mine[k])
                raise ConfigError(
                    "--out",
                    str(self.out),
                    "a new directory, or this one's own settings "
                    f"({', '.join(diff)} differ from {path})",
                )
        else:
            files.write_text(path, json.dumps(mine, indent=2) + "\n")
        journal = self.out / JOURNAL
        if journal.is_file():
            for line in journal.read_text(encoding="utf-8").splitlines():
                try:
                    e = Evaluation(**json.loads(line))
                except (ValueError, TypeError):
                    notes.append("a torn last line of the journal was ignored")
                    continue
                self.done[(e.generation, e.candidate, e.seed)] = e
        return notes

    def record(self, e: Evaluation) -> None:
        """Append one evaluation to the journal, flushed to disk."""
        self.done[(e.generation, e.candidate, e.seed)] = e
        with open(self.out / JOURNAL, "a", encoding="utf-8") as f:
            f.write(json.dumps(asdict(e), separators=(",", ":")) + "\n")
            f.flush()
            os.fsync(f.fileno())

    def network(self, x: np.ndarray, info: dict[str, Any]) -> Network:
        """The network of candidate weights ``x``."""
        s = self.settings
        return Network.from_genome(x, s.encoding(), s.action, s.hidden, s.max_wheel(), info)

    def candidate_file(self, generation: int, candidate: int) -> Path:
        """Where a candidate's network is written for its runs."""
        return self.out / CANDIDATES / f"g{generation:04d}" / f"c{candidate:03d}.npz"


def _runs(evo: Evolution, g: int, xs: Sequence[np.ndarray], todo: set) -> Iterator[Run]:
    """The runs of generation ``g`` not in the journal, writing their networks first."""
    s = evo.settings
    for c, x in enumerate(xs):
        missing = [seed for seed in s.seeds if (g, c, seed) in todo]
        if not missing:
            continue
        path = evo.candidate_file(g, c)
        path.parent.mkdir(parents=True, exist_ok=True)
        evo.network(x, {"generation": g, "candidate": c}).save(path)
        config = configuration_of(s.spec(str(path)))
        for seed in missing:
            yield Run(f"g{g}c{c}s{seed}", config, c, seed)


def fitness(s: Settings, row: dict[str, Any]) -> float:
    """One run's fitness (see the module docstring)."""
    credit = s.pickup_credit
    return s.weight_P * (row["delivered_P"] + credit * row["carried_P"]) + s.weight_NP * (
        row["delivered_NP"] + credit * row["carried_NP"]
    )


def evolve(
    out: str | Path,
    settings: Settings,
    generations: int,
    *,
    workers: int = 1,
    scheduler: str | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Run (or resume) the evolution to ``generations`` generations; the summary.

    Args:
        out: the evolution directory.
        settings: what to evolve (must equal the directory's, when it has some).
        generations: how many generations in all (those already in the journal count).
        workers: local processes for the candidates' runs (1: this process).
        scheduler: a Dask scheduler address, or ``local``.
        progress: show a progress bar (evaluations, with rate and ETA).
    """
    from cmaes import CMA
    from tqdm import tqdm

    from epuck_swarm.sweep import executor

    settings.check()
    if generations < 1:
        raise ConfigError("--generations", generations, "an integer >= 1")
    evo = Evolution(Path(out), settings)
    notes = evo.open()
    s = settings
    n = s.dimension
    es = CMA(
        mean=s.start(),
        sigma=s.sigma,
        seed=int(np.random.SeedSequence([s.seed]).generate_state(1)[0] % (2**31)),
        population_size=s.population,
    )
    total = generations * s.population * len(s.seeds)
    bar = tqdm(
        total=total,
        initial=min(total, len(evo.done)),
        desc="evaluations",
        unit="run",
        disable=not progress,
        file=sys.stderr,
    )
    history: list[dict[str, Any]] = []
    best: tuple[float, np.ndarray | None, int] = (-math.inf, None, -1)
    executed = 0
    t_start = time.perf_counter()
    try:
        for g in range(generations):
            xs = [es.ask() for _ in range(s.population)]
            hashes = [genome_hash(x) for x in xs]
            keys = {(g, c, seed) for c in range(s.population) for seed in s.seeds}
            for key in keys & set(evo.done):
                if evo.done[key].genome != hashes[key[1]]:
                    raise ConfigError(
                        "--out",
                        str(evo.out),
                        "a journal this evolution replays: generation "
                        f"{g} candidate {key[1]} differs from the one it recorded",
                    )
            todo = keys - set(evo.done)
            t_gen = time.perf_counter()
            if todo:
                runs = _runs(evo, g, xs, todo)
                _, stream = executor(
                    runs, workers=workers, scheduler=scheduler, n_todo=len(todo), fn=evaluate
                )
                for run, row in stream:
                    if row.get("status") != "ok":
                        raise RuntimeError(f"candidate run {run.run_id} failed: {row['error']}")
                    c, seed = run.index, run.seed
                    evo.record(
                        Evaluation(
                            g,
                            c,
                            seed,
                            hashes[c],
                            fitness(s, row),
                            int(row["delivered_P"]),
                            int(row["delivered_NP"]),
                            int(row["carried"]),
                            float(row["E_P"]),
                            float(row["E_NP"]),
                            float(row["seconds"]),
                            int(row["carried_P"]),
                            int(row["carried_NP"]),
                        )
                    )
                    executed += 1
                    bar.update(1)
            scores = np.array(
                [
                    np.mean([evo.done[(g, c, seed)].fitness for seed in s.seeds])
                    for c in range(s.population)
                ]
            )
            es.tell([(x, -float(f)) for x, f in zip(xs, scores, strict=True)])
            top = int(np.argmax(scores))
            if scores[top] > best[0]:
                best = (float(scores[top]), xs[top], g)
            core = sum(evo.done[k].seconds for k in keys)
            history.append(
                {
                    "generation": g,
                    "best": float(scores.max()),
                    "median": float(np.median(scores)),
                    "mean": float(scores.mean()),
                    "worst": float(scores.min()),
                    "best_so_far": best[0],
                    "sigma": float(es._sigma),  # the step size after this generation
                    "evaluations": (g + 1) * s.population * len(s.seeds),
                    "core_seconds": core,
                    "wall_seconds": time.perf_counter() - t_gen if todo else None,
                }
            )
            _clear(evo.out / CANDIDATES / f"g{g:04d}")
    finally:
        bar.close()
    assert best[1] is not None
    evo.network(best[1], {"generation": best[2], "fitness": best[0], "settings": s.as_json()}).save(
        evo.out / "best.npz"
    )
    evo.network(es.mean, {"generation": generations - 1, "settings": s.as_json()}).save(
        evo.out / "mean.npz"
    )
    files.write_text(evo.out / HISTORY, json.dumps(history, indent=2) + "\n")
    curve = plot_curve(history, evo.out / "curve.png", s)
    core_seconds = sum(e.seconds for e in evo.done.values() if e.generation < generations)
    return {
        "out": str(evo.out),
        "generations": generations,
        "population": s.population,
        "dimension": n,
        "evaluations": generations * s.population * len(s.seeds),
        "executed_now": executed,
        "core_hours": core_seconds / 3600.0,
        "wall_seconds_now": time.perf_counter() - t_start,
        "best_fitness": best[0],
        "best_generation": best[2],
        "best": str(evo.out / "best.npz"),
        "curve": str(curve),
        "notes": notes,
    }


def _clear(directory: Path) -> None:
    """Remove a finished generation's candidate files (the journal keeps their fitness)."""
    if directory.is_dir():
        for f in directory.iterdir():
            f.unlink()
        directory.rmdir()


BASELINES = "baselines.json"


def baselines(
    out: str | Path, settings: Settings, algorithms: Sequence[str], workers: int = 1
) -> dict[str, float]:
    """Each algorithm's fitness on the training seeds, by the evolution's own measure.

    Computed once per algorithm and kept in ``DIR/baselines.json``: the lines the learning
    curve is read against.
    """
    from epuck_swarm.sweep import executor

    path = Path(out) / BASELINES
    known: dict[str, float] = json.loads(path.read_text()) if path.is_file() else {}
    todo = [a for a in algorithms if a not in known]
    runs = [
        Run(f"{a}-s{seed}", configuration_of(settings.spec("", algorithm=a)), k, seed)
        for k, a in enumerate(todo)
        for seed in settings.seeds
    ]
    scores: dict[str, list[float]] = {a: [] for a in todo}
    if runs:
        _, stream = executor(runs, workers=workers, n_todo=len(runs), fn=evaluate)
        for run, row in stream:
            if row.get("status") != "ok":
                raise RuntimeError(f"baseline run {run.run_id} failed: {row['error']}")
            scores[todo[run.index]].append(fitness(settings, row))
    known.update({a: float(np.mean(v)) for a, v in scores.items()})
    files.write_text(path, json.dumps(known, indent=2) + "\n")
    return {a: known[a] for a in algorithms}


def plot_curve(
    history: list[dict[str, Any]],
    path: Path,
    s: Settings,
    lines: dict[str, float] | None = None,
) -> Path:
    """The learning curve: best, median and worst fitness per generation, and the best so far.

    ``lines``: other controllers' fitness on the same seeds, drawn across (:func:`baselines`).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 4.0), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    g = [h["generation"] for h in history]
    ax.fill_between(
        g, [h["worst"] for h in history], [h["best"] for h in history], alpha=0.2, label="range"
    )
    ax.plot(g, [h["median"] for h in history], label="median")
    ax.plot(g, [h["best"] for h in history], label="best")
    ax.plot(g, [h["best_so_far"] for h in history], "k--", lw=1, label="best so far")
    for k, (name, value) in enumerate((lines or {}).items()):
        ax.axhline(value, color=f"C{k + 2}", lw=1, ls=":", label=f"{name} (same seeds)")
    ax.set_xlabel("generation")
    ax.set_ylabel(f"fitness (mean over {len(s.seeds)} training seeds)")
    ax.set_title(
        f"CMA-ES, {s.population} candidates x {len(s.seeds)} seeds, {s.dimension} weights; "
        f"{s.distribution} Λ={s.size} p={s.density}",
        fontsize=9,
    )
    ax.legend(fontsize=8)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    files.write_bytes(path, buffer.getvalue())
    return path


def _ints(text: str, flag: str) -> tuple[int, ...]:
    try:
        return tuple(int(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise ConfigError(flag, text, "comma-separated integers") from None


def main(argv: list[str] | None = None) -> int:
    """The command line (``python -m epuck_swarm.analysis.evolve --help``)."""
    d = Settings()
    p = argparse.ArgumentParser(
        prog="python -m epuck_swarm.analysis.evolve",
        description="Evolve the weights of a small network shared by every robot with "
        "CMA-ES, each candidate run on the training seeds of one training world; resumable "
        "(run the same command again). docs/learning.md.",
    )
    p.add_argument("--out", required=True, help="the evolution directory")
    p.add_argument("--generations", type=int, default=30, help="generations in all (30)")
    p.add_argument("--population", type=int, default=d.population, help="candidates (16)")
    p.add_argument("--sigma", type=float, default=d.sigma, help="initial step size (0.5)")
    p.add_argument(
        "--init", default="", help="start the search at this network's weights (NAME.npz); none: 0"
    )
    p.add_argument("--seed", type=int, default=d.seed, help="CMA-ES's seed (0)")
    p.add_argument("--seeds", default="0,1,2", help="training seeds (0,1,2)")
    p.add_argument("--backend", default=d.backend)
    p.add_argument("--distribution", default=d.distribution)
    p.add_argument("--size", type=int, default=d.size)
    p.add_argument("--density", type=float, default=d.density)
    p.add_argument("--ratio", type=float, default=d.ratio)
    p.add_argument("--tau", type=float, default=d.tau)
    p.add_argument("--swarm-density", type=float, default=d.swarm_density)
    p.add_argument("--steps", type=int, default=d.steps, help="trial length (400)")
    p.add_argument(
        "--action", default=d.action, help="heading (both backends) or wheels (continuous)"
    )
    p.add_argument("--hidden", default="4", help="hidden layer sizes, comma-separated (4)")
    p.add_argument(
        "--blocks",
        default=",".join(d.blocks),
        help=f"observation blocks among {', '.join(BLOCKS)} ({','.join(d.blocks)})",
    )
    p.add_argument("--camera-slots", type=int, default=d.camera_slots)
    p.add_argument("--weight-p", type=float, default=d.weight_P)
    p.add_argument("--weight-np", type=float, default=d.weight_NP)
    p.add_argument("--pickup-credit", type=float, default=d.pickup_credit)
    p.add_argument(
        "--baselines",
        default="",
        help="algorithms whose fitness on the training seeds the curve shows, comma-separated "
        "(run once, kept in DIR/baselines.json)",
    )
    p.add_argument("--workers", type=int, default=1, help="local processes (1)")
    p.add_argument("--scheduler", help="a Dask scheduler address, or local")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    a = p.parse_args(argv)
    try:
        if a.action not in ("wheels", "heading"):
            raise ConfigError("--action", a.action, "wheels, heading")
        settings = Settings(
            backend=a.backend,
            distribution=a.distribution,
            size=a.size,
            density=a.density,
            ratio=a.ratio,
            tau=a.tau,
            swarm_density=a.swarm_density,
            steps=a.steps,
            seeds=_ints(a.seeds, "--seeds"),
            action=a.action,
            hidden=_ints(a.hidden, "--hidden"),
            blocks=tuple(b for b in a.blocks.split(",") if b),
            camera_slots=a.camera_slots,
            population=a.population,
            sigma=a.sigma,
            init=a.init,
            seed=a.seed,
            weight_P=a.weight_p,
            weight_NP=a.weight_np,
            pickup_credit=a.pickup_credit,
        )
        if a.workers < 1:
            raise ConfigError("--workers", a.workers, "an integer >= 1")
        summary = evolve(
            a.out,
            settings,
            a.generations,
            workers=a.workers,
            scheduler=a.scheduler,
            progress=not (a.quiet or a.json),
        )
        names = [n for n in a.baselines.split(",") if n]
        if names:
            from epuck_swarm import registry

            for n in names:
                registry.get(n, "--baselines")
            lines = baselines(a.out, settings, names, a.workers)
            history = json.loads((Path(a.out) / HISTORY).read_text(encoding="utf-8"))
            plot_curve(history, Path(summary["curve"]), settings, lines)
            summary["baselines"] = lines
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if a.json:
        print(json.dumps(summary, indent=2))
    else:
        print(
            f"{summary['generations']} generations x {summary['population']} candidates "
            f"({summary['dimension']} weights): {summary['evaluations']} evaluations, "
            f"{summary['core_hours']:.3f} core-hours; best fitness {summary['best_fitness']:.2f} "
            f"(generation {summary['best_generation']}) -> {summary['best']}; curve "
            f"{summary['curve']}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
