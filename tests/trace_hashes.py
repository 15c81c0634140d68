"""Trace hashes: one digest of everything a run does, for holding behaviour bit for bit.

A case is a :class:`~epuck_swarm.runspec.RunSpec` and a seed. Its trace is every robot's
true pose after every step (``backend.poses()``, float64 bytes), the recorder's series and
the run's finals (efficiencies, deliveries, motion totals with the stuck map, the
algorithm's measures, the fault log): three SHA-256 digests.

The cases cover every built-in algorithm on every backend it runs on, every item
distribution, faults (destroyed robots, faulty scouts), odometry and proximity noise, the
e-puck's sensors, non-default controller branches, scenarios A and B (shortened) and a run
that checkpoints. The script uses only the public API that exists at every commit we compare
with (``RunSpec``, ``Trial.build``, an observer reading poses), so the same file runs on an
old worktree:

    cd /work/wt/fcdb337 && .venv/bin/python /path/to/tests/trace_hashes.py --out hashes.json

``tests/test_trace_hashes.py`` recomputes them and compares with the fixture recorded that
way (``tests/data/trace_hashes.json``, its header says at which commit).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from epuck_swarm.runspec import RunSpec
from epuck_swarm.trial import Trial

FIXTURE = Path(__file__).resolve().parent / "data" / "trace_hashes.json"


@dataclass(frozen=True)
class Case:
    """One run whose trace is hashed.

    Attributes:
        name: the case's id in the fixture.
        spec: RunSpec keyword arguments.
        seed: the run's seed.
        checkpoint_every: write checkpoints this often (0: never); a checkpointing run goes
            on from the trial rebuilt from each checkpoint.
    """

    name: str
    spec: dict[str, Any]
    seed: int = 1
    checkpoint_every: int = 0
    tags: tuple[str, ...] = field(default=())


def _grid(name, algorithm, seed=1, steps=600, **kw) -> Case:
    base = dict(
        algorithm=algorithm,
        backend="grid",
        size=40,
        density=0.3,
        swarm_density=0.5,
        steps=steps,
        record_every=50,
    )
    return Case(name, {**base, **kw}, seed)


def _cont(name, algorithm, seed=1, steps=150, **kw) -> Case:
    base = dict(
        algorithm=algorithm,
        backend="continuous",
        size=30,
        density=0.25,
        swarm_density=0.5,
        steps=steps,
        record_every=25,
    )
    return Case(name, {**base, **kw}, seed)


_HB_VARIANT = {
    "quality_model": "linear",
    "make_way": False,
    "empty_scout_role": "scout",
    "empty_scout_p": False,
    "refresh_site": False,
    "rule2_site": False,
    "t_wait": 60,
    "f_max": 40,
    "t_explore": 90,
    "alpha": 0.3,
    "rho": 0.5,
    "phi": 0.1,
}

CASES: tuple[Case, ...] = (
    # --- grid: every grid algorithm, every distribution
    _grid("grid-naive-uniform", "naive", distribution="uniform"),
    _grid(
        "grid-naive-clustered-noise",
        "naive",
        seed=2,
        distribution="clustered",
        params={"sensors": {"proximity_noise": 0.05}, "physics": {"odometry_noise": 0.05}},
    ),
    _grid("grid-desert_ant-gaussian", "desert_ant", distribution="gaussian", density=0.6),
    _grid(
        "grid-desert_ant-vein-beacon-odo",
        "desert_ant",
        seed=3,
        distribution="vein",
        params={"desert_ant": {"home_by": "beacon"}, "physics": {"odometry_noise": 0.1}},
    ),
    _grid("grid-honey_bee-uniform", "honey_bee", distribution="uniform", density=0.5, tau=0.0),
    _grid(
        "grid-honey_bee-variant",
        "honey_bee",
        seed=4,
        distribution="gaussian",
        density=0.7,
        params={"honey_bee": _HB_VARIANT},
    ),
    _grid(
        "grid-honey_bee-faults",
        "honey_bee",
        seed=5,
        distribution="clustered",
        params={
            "faults": {
                "faulty_scout_fraction": 0.3,
                "destroy_fraction": 0.3,
                "destroy_step": 300,
                "destroy_target": "scout",
            },
            "sensors": {"proximity_noise": 0.03},
        },
    ),
    _grid(
        "grid-threshold-vein",
        "threshold",
        distribution="vein",
        density=0.4,
        params={"threshold": {"t_decide": 5}},
    ),
    _grid(
        "grid-threshold_learning-clustered",
        "threshold_learning",
        seed=6,
        distribution="clustered",
        density=0.5,
        params={"threshold_learning": {"t_decide": 4, "xi": 0.01, "phi": 0.02}},
    ),
    _grid(
        "grid-naive-faults-destroy0",
        "naive",
        seed=7,
        distribution="gaussian",
        params={"faults": {"destroy_fraction": 0.25, "destroy_step": 0}},
    ),
    _grid(
        "grid-desert_ant-faults-NP",
        "desert_ant",
        seed=8,
        distribution="uniform",
        params={"faults": {"destroy_fraction": 0.4, "destroy_step": 200, "destroy_target": "NP"}},
    ),
    _grid(
        "grid-threshold-faults-noise",
        "threshold",
        seed=9,
        distribution="gaussian",
        params={
            "faults": {"destroy_fraction": 0.2, "destroy_step": 250},
            "sensors": {"proximity_noise": 0.05},
            "physics": {"odometry_noise": 0.05},
        },
    ),
    # scenarios A and B (worlds/scenario_a.toml, scenario_b.toml), shortened
    Case(
        "grid-scenario_a",
        dict(
            algorithm="honey_bee",
            backend="grid",
            distribution="uniform",
            size=100,
            density=0.5,
            ratio=0.75,
            tau=0.0,
            swarm_density=0.5,
            steps=600,
            record_every=100,
        ),
        1,
    ),
    Case(
        "grid-scenario_b",
        dict(
            algorithm="honey_bee",
            backend="grid",
            distribution="gaussian",
            size=100,
            density=0.9,
            ratio=0.2,
            tau=0.8,
            swarm_density=0.5,
            steps=900,
            record_every=100,
        ),
        1,
    ),
    Case(
        "grid-scenario_b-naive",
        dict(
            algorithm="naive",
            backend="grid",
            distribution="gaussian",
            size=100,
            density=0.9,
            ratio=0.2,
            tau=0.8,
            swarm_density=0.5,
            steps=300,
            record_every=100,
        ),
        2,
    ),
    Case(
        "grid-honey_bee-checkpoint",
        dict(
            algorithm="honey_bee", backend="grid", size=30, density=0.4, steps=120, record_every=40
        ),
        10,
        50,
    ),
    # --- continuous: every algorithm
    _cont("cont-naive-uniform", "naive", distribution="uniform"),
    _cont(
        "cont-naive-clustered-noise",
        "naive",
        seed=2,
        distribution="clustered",
        params={"sensors": {"proximity_noise": 0.05}, "physics": {"odometry_noise": 0.05}},
    ),
    _cont("cont-desert_ant-gaussian", "desert_ant", distribution="gaussian", density=0.5),
    _cont(
        "cont-desert_ant-pi-vein",
        "desert_ant",
        seed=3,
        distribution="vein",
        params={"desert_ant": {"home_by": "pi"}},
    ),
    _cont("cont-honey_bee-uniform", "honey_bee", distribution="uniform", tau=0.2),
    _cont(
        "cont-honey_bee-variant-faults",
        "honey_bee",
        seed=4,
        distribution="gaussian",
        density=0.5,
        params={
            "honey_bee": _HB_VARIANT,
            "faults": {"faulty_scout_fraction": 0.3, "destroy_fraction": 0.25, "destroy_step": 80},
        },
    ),
    _cont(
        "cont-threshold-vein",
        "threshold",
        distribution="vein",
        params={"threshold": {"t_decide": 3}},
    ),
    _cont(
        "cont-threshold_learning-clustered",
        "threshold_learning",
        seed=6,
        distribution="clustered",
        params={"threshold_learning": {"t_decide": 3}},
    ),
    _cont(
        "cont-braitenberg-epuck",
        "braitenberg",
        distribution="uniform",
        params={"sensors": {"model": "epuck"}},
    ),
    _cont(
        "cont-braitenberg-linear",
        "braitenberg",
        seed=2,
        distribution="gaussian",
        params={
            "braitenberg": {"ambient": 0.0, "full_scale": 1.0},
            "faults": {"destroy_fraction": 0.2, "destroy_step": 60},
        },
    ),
    _cont(  # the Webots emulation: the shipped obstacle avoider, 26 ticks a step
        "cont-webots-avoid_obstacles",
        "webots",
        steps=12,
        record_every=4,
        distribution="uniform",
    ),
    _cont(
        "cont-evolved",
        "evolved",
        distribution="uniform",
        params={"faults": {"destroy_fraction": 0.2, "destroy_step": 60}},
    ),
    _grid("grid-evolved", "evolved", steps=300, distribution="uniform"),
    _cont(
        "cont-naive-epuck-faults",
        "naive",
        seed=7,
        distribution="uniform",
        params={
            "sensors": {"model": "epuck"},
            "physics": {"odometry_noise": 0.02},
            "faults": {"destroy_fraction": 0.3, "destroy_step": 0},
        },
    ),
    Case(
        "cont-scenario_b",
        dict(
            algorithm="honey_bee",
            backend="continuous",
            distribution="gaussian",
            size=100,
            density=0.9,
            ratio=0.2,
            tau=0.8,
            swarm_density=0.5,
            steps=60,
            record_every=20,
        ),
        1,
    ),
    Case(
        "cont-scenario_a",
        dict(
            algorithm="honey_bee",
            backend="continuous",
            distribution="uniform",
            size=100,
            density=0.5,
            ratio=0.75,
            tau=0.0,
            swarm_density=0.5,
            steps=40,
            record_every=20,
        ),
        1,
    ),
    Case(
        "cont-desert_ant-checkpoint",
        dict(
            algorithm="desert_ant",
            backend="continuous",
            size=20,
            density=0.3,
            steps=60,
            record_every=20,
        ),
        11,
        25,
    ),
)


def _plain(v: Any) -> Any:
    """A value as canonical JSON-able data (numpy scalars and arrays as Python values)."""
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_plain(x) for x in v]
    if isinstance(v, np.ndarray):
        return _plain(v.tolist())
    if isinstance(v, np.generic):
        return _plain(v.item())
    if isinstance(v, float) and math.isnan(v):
        return "nan"
    return v


def _digest(value: Any) -> str:
    text = json.dumps(_plain(value), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


class PoseTrace:
    """An observer that hashes every robot's true pose after every step."""

    def __init__(self, keep_steps: bool = False) -> None:
        self._hash = hashlib.sha256()
        self.keep_steps = keep_steps
        self.steps: list[str] = []

    def start(self, trial: Any) -> None:
        self._add(trial)

    def after_step(self, trial: Any) -> None:
        self._add(trial)

    def finish(self, trial: Any) -> None:
        pass

    def _add(self, trial: Any) -> None:
        poses = np.ascontiguousarray(np.asarray(trial.backend.poses(), dtype="<f8"))
        data = poses.tobytes()
        self._hash.update(data)
        if self.keep_steps:
            self.steps.append(hashlib.sha256(data).hexdigest()[:16])

    def hexdigest(self) -> str:
        return self._hash.hexdigest()


#: The finals: every ``TrialResult.final()`` value but the wall time, with the whole motion.
def finals(result: Any) -> dict[str, Any]:
    out = {k: v for k, v in result.final().items() if k != "wall_seconds"}
    out["motion"] = result.motion
    out["measures"] = result.measures
    out["fault_log"] = result.config.get("fault_log")
    out["step_seconds"] = result.step_seconds
    return out


def run_case(case: Case, keep_steps: bool = False, per_robot: bool = False) -> dict[str, Any]:
    """The case's three digests (and, with ``keep_steps``, each step's pose digest).

    ``per_robot``: on the per-robot path even where the algorithm has a swarm program (an
    option older commits lack: they have only that path).
    """
    trace = PoseTrace(keep_steps)
    spec = RunSpec(**case.spec)
    extra = {"per_robot": True} if per_robot else {}
    trial = Trial.build(spec, case.seed, observers=[trace], **extra)
    if case.checkpoint_every:
        with tempfile.TemporaryDirectory() as tmp:
            result = trial.run(checkpoint_every=case.checkpoint_every, checkpoints=Path(tmp))
    else:
        result = trial.run()
    out: dict[str, Any] = {
        "poses": trace.hexdigest(),
        "series": _digest(result.series),
        "finals": _digest(finals(result)),
    }
    if keep_steps:
        out["steps"] = trace.steps
        out["series_data"] = _plain(result.series)
        out["finals_data"] = _plain(finals(result))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, help="write the hashes (JSON) here")
    ap.add_argument("--only", nargs="*", default=None, help="case names to run")
    ap.add_argument("--commit", default="", help="the commit recorded in the fixture header")
    ap.add_argument("--steps", action="store_true", help="keep per-step digests (debugging)")
    ap.add_argument("--per-robot", action="store_true", help="take the per-robot path")
    args = ap.parse_args(argv)
    cases = [c for c in CASES if args.only is None or c.name in args.only]
    hashes: dict[str, Any] = {}
    for case in cases:
        t0 = time.perf_counter()
        hashes[case.name] = run_case(case, args.steps, args.per_robot)
        print(f"{case.name}: {time.perf_counter() - t0:.2f} s", file=sys.stderr)
    doc = {"commit": args.commit, "cases": hashes}
    text = json.dumps(doc, indent=1, sort_keys=True) + "\n"
    if args.out:
        args.out.write_text(text)
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
