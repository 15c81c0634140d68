"""Stress benchmark: a large continuous swarm for a whole trial; escapes, tunnelling, memory.

Run with ``python -m epuck_swarm.stress`` (defaults: 500 robots, p = 0.9, Lambda = 500,
70,000 ticks: the source's 10,000-step trial at 7 ticks per step). After every tick it
checks, cheaply, the deepest overlap of a robot with an item, a wall or another robot (a
fraction of the robot radius), whether a robot is outside the arena and whether a robot's
centre is inside an item's square (tunnelled). Every ``--check-every`` ticks it also checks
the items ledger and records the resident memory (RSS) and the overlap at that tick.
It prints one JSON object; the exit code is 1 if a robot escaped or tunnelled, and 2 (one
line on stderr) for a bad flag.
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import time
from typing import TYPE_CHECKING, cast

import numpy as np
from scipy.spatial import cKDTree

from .cli import os_error
from .errors import ConfigError
from .runspec import RunSpec, params_from_text
from .trial import Trial

if TYPE_CHECKING:
    from .backends.continuous import ContinuousBackend


def rss_mb() -> float:
    """The resident set size of this process now (MB), from /proc (peak RSS elsewhere)."""
    try:
        with open("/proc/self/statm", encoding="ascii") as f:
            pages = int(f.read().split()[1])
        return pages * resource.getpagesize() / 2**20
    except OSError:  # pragma: no cover - not Linux
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def neighbour_pairs(centres: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """All ordered index pairs ``(i, j)``, ``i != j``, with centres at most ``radius`` apart."""
    if len(centres) < 2:
        e = np.zeros(0, dtype=np.int64)
        return e, e
    pairs = cKDTree(centres).query_pairs(radius, output_type="ndarray").astype(np.int64)
    return np.concatenate([pairs[:, 0], pairs[:, 1]]), np.concatenate([pairs[:, 1], pairs[:, 0]])


def overlap(backend) -> tuple[float, int, int]:
    """The deepest overlap, the robots outside the arena and the robots tunnelled, now.

    The overlap is that of any robot's disc with an item's square, a wall or another
    robot's disc, as a fraction of the robot radius. An item that overlaps a robot has its
    centre within r + h sqrt 2 < 1 cell of the robot's, so the robot's own cell and its 8
    neighbours hold it; robot pairs come from a k-d tree. A robot is tunnelled when its
    centre lies inside an item's square.

    Returns:
        ``(worst, outside, tunnelled)``.
    """
    pose = backend.poses()
    x, y, r, size = pose[:, 0], pose[:, 1], backend.radius, backend.size
    if not backend.n_robots:
        return 0.0, 0, 0
    worst = np.maximum.reduce([r - x, r - y, x + r - size, y + r - size, np.zeros_like(x)])
    d = np.array([-1, 0, 1])
    dx, dy = (a.ravel() for a in np.meshgrid(d, d, indexing="ij"))
    cx, cy = np.floor(x).astype(np.int64), np.floor(y).astype(np.int64)
    nx, ny = cx[:, None] + dx[None, :], cy[:, None] + dy[None, :]
    inside = (nx >= 0) & (ny >= 0) & (nx < size) & (ny < size)
    lattice = backend.lattice()
    item = np.zeros_like(inside)
    item[inside] = lattice[nx[inside], ny[inside]] != 0
    half = backend.half
    gx = np.maximum(np.abs(x[:, None] - nx - 0.5) - half, 0.0)
    gy = np.maximum(np.abs(y[:, None] - ny - 0.5) - half, 0.0)
    worst = np.maximum(worst, np.where(item, r - np.hypot(gx, gy), 0.0).max(axis=1))
    if backend.n_robots > 1:
        i, j = neighbour_pairs(pose[:, :2], 2 * r)
        if i.size:
            np.maximum.at(worst, i, 2 * r - np.hypot(x[i] - x[j], y[i] - y[j]))
    outside = (x < 0) | (y < 0) | (x > size) | (y > size)
    centre = item & (np.abs(x[:, None] - nx - 0.5) < half) & (np.abs(y[:, None] - ny - 0.5) < half)
    return float(worst.max() / r), int(outside.sum()), int(centre.any(axis=1).sum())


class TickCheck:
    """The per-tick check: :func:`overlap` after every tick (about 4 % of a 500-robot tick).

    Attributes:
        worst: the deepest overlap seen (fraction of the robot radius).
        escaped: robot-ticks with a robot outside the arena.
        tunnelled: robot-ticks with a robot's centre inside an item's square.
        ticks: ticks checked.
        seconds: time spent checking.
    """

    def __init__(self, backend):
        self.b = backend
        self.worst = 0.0
        self.escaped = self.tunnelled = self.ticks = 0
        self.seconds = 0.0

    def __call__(self) -> None:
        """Check the swarm after one tick."""
        t0 = time.perf_counter()
        worst, outside, tunnelled = overlap(self.b)
        self.worst = max(self.worst, worst)
        self.escaped += outside
        self.tunnelled += tunnelled
        self.ticks += 1
        self.seconds += time.perf_counter() - t0


def stress(
    robots: int = 500,
    density: float = 0.9,
    size: int = 500,
    ticks: int = 70_000,
    check_every: int = 700,
    algorithm: str = "naive",
    seed: int = 0,
    params: dict | None = None,
) -> dict:
    """Run the stress trial and return its measurements.

    Args:
        robots: swarm size (c = robots / size).
        density: item density p.
        size: arena side Lambda (cells).
        ticks: physics control ticks to run (rounded up to whole steps).
        check_every: ticks between the full checks (rounded up to whole steps); the overlap,
            escapes and tunnelling are checked after every tick.
        algorithm: the controller.
        seed: the run's seed.
        params: parameter overrides by section (``RunSpec.params``), e.g.
            ``{"physics": {"substep_travel": 0.025}}``.
    """
    spec = RunSpec(
        algorithm=algorithm,
        backend="continuous",
        size=size,
        density=density,
        swarm_density=robots / size,
        steps=10**9,
        params=params or {},
    )
    trial = Trial.build(spec, seed)
    backend = cast("ContinuousBackend", trial.backend)  # backend="continuous" above
    tick_check = backend.after_tick = TickCheck(backend)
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
            pen, out, inside = overlap(backend)
            worst, escaped, tunnelled = max(worst, pen), escaped + out, tunnelled + inside
            samples.append(
                {
                    "tick": s * per_step,
                    "rss_mb": round(rss_mb(), 1),
                    "penetration": round(pen, 5),
                    "outside": out,
                    "in_item": inside,
                    "seconds": round(time.perf_counter() - t0, 1),
                }
            )
    rss = [p["rss_mb"] for p in samples]
    half = len(rss) // 2
    wall = time.perf_counter() - t0
    # every tick, the sampled ones included: robot-ticks outside the arena or in an item
    escaped, tunnelled = max(escaped, tick_check.escaped), max(tunnelled, tick_check.tunnelled)
    return {
        "robots": backend.n_robots,
        "size": size,
        "density": density,
        "ticks": steps * per_step,
        "substeps_per_tick": backend.substeps,
        "algorithm": algorithm,
        "seed": seed,
        "wall_seconds": wall,
        "worst_penetration": worst,
        "escaped": escaped,
        "tunnelled": tunnelled,
        "worst_overlap_every_tick": tick_check.worst,
        "ticks_checked": tick_check.ticks,
        "tick_check_share": tick_check.seconds / wall if wall else 0.0,
        "rss_first_mb": rss[0],
        "rss_last_mb": rss[-1],
        "rss_max_mb": max(rss),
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
    p.add_argument(
        "--ticks",
        type=int,
        default=70_000,
        help="ticks to run (default 70000: a whole 10,000-step trial)",
    )
    p.add_argument(
        "--check-every",
        type=int,
        default=700,
        help="ticks between checks (default 700 = 100 steps)",
    )
    p.add_argument("--algorithm", default="naive", help="controller (default naive)")
    p.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    p.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="SECTION.NAME=VALUE",
        help="any engine or controller parameter, as for epuck-swarm run (repeatable)",
    )
    a = p.parse_args(argv)
    try:
        result = stress(
            a.robots,
            a.density,
            a.size,
            a.ticks,
            a.check_every,
            a.algorithm,
            a.seed,
            params_from_text(a.param),
        )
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
