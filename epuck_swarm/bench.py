"""Benchmarks: robot-ticks (continuous) or robot-steps (grid) per second at stated sizes.

World building and warm-up are not timed. The split says where a tick's time goes:
physics (pymunk substeps and odometry), avoidance (the flocking-attractor fan), sensing (the
controllers' Perceptions) and controllers (their ``act``).
"""

from __future__ import annotations

import os
import platform
import time
from dataclasses import dataclass

from .runspec import RunSpec
from .trial import Trial

#: The standard table: 50 and 500 robots at p = 0.2 and 0.9 on Lambda = 500 (issue 2).
STANDARD = [(500, 0.2, 50), (500, 0.9, 50), (500, 0.2, 500), (500, 0.9, 500)]

#: Steps run before timing, so the swarm has left the packed start block.
WARMUP_STEPS = 5


@dataclass(frozen=True)
class Point:
    """One benchmark configuration."""

    backend: str
    algorithm: str
    size: int
    density: float
    robots: int
    ticks: int


def machine() -> str:
    """A one-line description of where the numbers were taken."""
    cpus = os.cpu_count()
    cpu = platform.processor() or platform.machine()
    return f"{cpu}, {cpus} cores, Python {platform.python_version()}"


def run_point(p: Point, seed: int = 0) -> dict:
    """Time one point and return its row."""
    spec = RunSpec(
        algorithm=p.algorithm,
        backend=p.backend,
        size=p.size,
        density=p.density,
        swarm_density=p.robots / p.size,
        steps=10**9,
    )
    t_build = time.perf_counter()
    trial = Trial.build(spec, seed)
    build = time.perf_counter() - t_build
    for _ in range(WARMUP_STEPS):
        trial.step()
    backend = trial.backend
    per_step = backend.engine.physics.ticks_per_step if p.backend == "continuous" else 1
    steps = max(1, -(-p.ticks // per_step))
    timing0 = dict(getattr(backend, "timing", {}))
    ctrl0 = trial.controller_seconds
    t0 = time.perf_counter()
    for _ in range(steps):
        trial.step()
    wall = time.perf_counter() - t0
    ticks = steps * per_step
    timing = {k: v - timing0.get(k, 0.0) for k, v in getattr(backend, "timing", {}).items()}
    split = {f"{k}_share": v / wall for k, v in sorted(timing.items())}
    split["controllers_share"] = (trial.controller_seconds - ctrl0) / wall
    split["other_share"] = max(0.0, 1.0 - sum(split.values()))
    n = backend.n_robots
    unit = "robot_ticks_per_s" if p.backend == "continuous" else "robot_steps_per_s"
    row = {
        "backend": p.backend,
        "algorithm": p.algorithm,
        "size": p.size,
        "density": p.density,
        "robots": n,
        "ticks": ticks,
        "steps": steps,
        "robot_ticks_per_s": n * ticks / wall,
        "seconds_per_tick": wall / ticks,
        "build_seconds": build,
        "machine": machine(),
        **split,
    }
    if unit != "robot_ticks_per_s":
        row[unit] = row["robot_ticks_per_s"]
    return row
