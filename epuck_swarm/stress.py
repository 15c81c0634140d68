"""Stress benchmark: a large continuous swarm for many ticks; escapes, tunnelling, memory.

Run with ``python -m epuck_swarm.stress`` (defaults: 500 robots, p = 0.9, Lambda = 500,
10,000 ticks). Every ``--check-every`` ticks it records the worst penetration (a fraction
of the robot radius), whether any robot is outside the arena or inside an item's square
(tunnelled: its centre within an item), the items ledger, and the resident memory (RSS). It
prints one JSON object; the exit code is 1 if a robot escaped or tunnelled.
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import time

import numpy as np

from .cli import os_error
from .errors import ConfigError
from .runspec import RunSpec
from .trial import Trial


def rss_mb() -> float:
    """The resident set size of this process now (MB), from /proc (peak RSS elsewhere)."""
    try:
        with open("/proc/self/statm", encoding="ascii") as f:
            pages = int(f.read().split()[1])
        return pages * resource.getpagesize() / 2**20
    except OSError:  # pragma: no cover - not Linux
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _violations(backend) -> tuple[int, int]:
    """Robots outside the arena, and robots whose centre lies inside an item's square."""
    pose = backend.poses()
    x, y = pose[:, 0], pose[:, 1]
    outside = int(((x < 0) | (y < 0) | (x > backend.size) | (y > backend.size)).sum())
    cx = np.clip(np.floor(x).astype(int), 0, backend.size - 1)
    cy = np.clip(np.floor(y).astype(int), 0, backend.size - 1)
    inside_item = (backend.lattice()[cx, cy] != 0) & (np.abs(x - cx - 0.5) < backend.half) \
        & (np.abs(y - cy - 0.5) < backend.half)
    return outside, int(inside_item.sum())


def stress(robots: int = 500, density: float = 0.9, size: int = 500, ticks: int = 10_000,
           check_every: int = 700, algorithm: str = "naive", seed: int = 0) -> dict:
    """Run the stress trial and return its measurements.

    Args:
        robots: swarm size (c = robots / size).
        density: item density p.
        size: arena side Lambda (cells).
        ticks: physics control ticks to run (rounded up to whole steps).
        check_every: ticks between checks (rounded up to whole steps).
        algorithm: the controller.
        seed: the run's seed.
    """
    spec = RunSpec(algorithm=algorithm, backend="continuous", size=size, density=density,
                   swarm_density=robots / size, steps=10**9)
    trial = Trial.build(spec, seed)
    backend = trial.backend
    per_step = backend.engine.physics.ticks_per_step
    steps = -(-ticks // per_step)
    every = max(1, -(-check_every // per_step))
    samples = []
    worst = 0.0
    escaped = tunnelled = 0
    t0 = time.perf_counter()
    for s in range(1, steps + 1):
        trial.step()
        if s % every == 0 or s == steps:
            backend.ledger.check(backend.world_counts())
            pen = backend.penetration()
            out, inside = _violations(backend)
            worst, escaped, tunnelled = max(worst, pen), escaped + out, tunnelled + inside
            samples.append({"tick": s * per_step, "rss_mb": round(rss_mb(), 1),
                            "penetration": round(pen, 5), "outside": out, "in_item": inside,
                            "seconds": round(time.perf_counter() - t0, 1)})
    rss = [p["rss_mb"] for p in samples]
    half = len(rss) // 2
    return {
        "robots": backend.n_robots, "size": size, "density": density, "ticks": steps * per_step,
        "algorithm": algorithm, "seed": seed, "wall_seconds": time.perf_counter() - t0,
        "worst_penetration": worst, "escaped": escaped, "tunnelled": tunnelled,
        "rss_first_mb": rss[0], "rss_last_mb": rss[-1], "rss_max_mb": max(rss),
        "rss_growth_second_half_mb": rss[-1] - rss[half] if half else 0.0,
        "delivered": {k.name: v for k, v in backend.ledger.delivered.items()},
        "samples": samples,
    }


def main(argv: list[str] | None = None) -> int:
    """Command line: ``python -m epuck_swarm.stress [--robots N] [--ticks K] ...``."""
    p = argparse.ArgumentParser(prog="python -m epuck_swarm.stress", description=__doc__)
    p.add_argument("--robots", type=int, default=500, help="swarm size (default 500)")
    p.add_argument("--density", type=float, default=0.9, help="item density p (default 0.9)")
    p.add_argument("--size", type=int, default=500, help="arena side Lambda (default 500)")
    p.add_argument("--ticks", type=int, default=10_000, help="ticks to run (default 10000)")
    p.add_argument("--check-every", type=int, default=700, help="ticks between checks "
                   "(default 700 = 100 steps)")
    p.add_argument("--algorithm", default="naive", help="controller (default naive)")
    p.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    a = p.parse_args(argv)
    try:
        result = stress(a.robots, a.density, a.size, a.ticks, a.check_every, a.algorithm,
                        a.seed)
        print(json.dumps(result))
    except ConfigError as e:  # a bad flag: one line and exit 2, as the epuck-swarm command
        print(f"{p.prog}: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:
        print(f"{p.prog}: error: {os_error(e)}", file=sys.stderr)
        return 2
    return 1 if result["escaped"] or result["tunnelled"] else 0


if __name__ == "__main__":
    sys.exit(main())
