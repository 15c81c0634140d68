"""Benchmarks that time what a real run does: robot-ticks (continuous) or robot-steps (grid).

A point builds its world and trial (timed apart as ``setup_seconds``), runs ``warmup``
steps untimed so that the swarm has left the start block at the nest, then times a window
of steps exactly as ``epuck-swarm run`` executes them: sensing, the controllers, the body
and the Recorder, which samples every ``record_every`` steps and meters every step. The
split says where the window's time went (physics, avoidance, sensing, controllers,
observers, the rest).

For the continuous backend the window also says what the physics costs: the substeps a
tick takes (``substeps_per_tick``), the mean time of one ``space.step`` of the run's own
space in that window (``substep_seconds``), and ``overhead_ratio``, a tick's whole cost
over its substeps' (tick / (substeps x substep)): 1 would be a tick that costs nothing but
Chipmunk's work. For information, ``floor_ratio`` is a tick's cost over one raw pymunk step
of the same scene (the touchable items and the walls, one free disc per robot moving at
cruise speed, no joints, one step per tick).
"""

from __future__ import annotations

import os
import platform
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, cast

import numpy as np

from .runspec import RunSpec

# The trial and the recorder (scipy) are imported where a point runs: ``epuck-swarm bench``'s
# parser reads this module's tables, and ``--help`` must not pay for the engine.
if TYPE_CHECKING:
    from .backends.continuous import ContinuousBackend
    from .recorder import Recorder
    from .trial import Trial
    from .world import World

#: The standard table: 50 and 500 robots at p = 0.2 and 0.9 on Lambda = 500.
STANDARD = [(500, 0.2, 50), (500, 0.9, 50), (500, 0.2, 500), (500, 0.9, 500)]
#: The scaling table (``--scaling``): robots at Lambda = 500, p = 0.9.
SCALING = [(500, 0.9, n) for n in (50, 200, 500, 1000, 2000)]

#: Untimed steps before the window: the start block at the nest has emptied by then
#: (500 robots at Lambda = 500 leave it in about 40 steps).
WARMUP_STEPS = 100
#: Steps timed by default: 100 steps (700 continuous ticks; 100 grid steps are too few to
#: time well, so the grid window is ten times longer).
WINDOW_STEPS = {"continuous": 100, "grid": 1000}
#: Raw pymunk steps timed for the floor.
FLOOR_STEPS = 200


@dataclass(frozen=True)
class Point:
    """One benchmark configuration.

    Attributes:
        backend: continuous or grid.
        algorithm: the controller.
        size: Lambda.
        density: p.
        robots: swarm size; more than Lambda (c > 1) is allowed here, the extra robots
            starting on the free cells nearest the nest.
        steps: steps timed.
        warmup: untimed steps before them.
        distribution: of the generated world.
        webots: a Webots controller script the robots run (``algorithm`` is then
            ``webots``), or None.
    """

    backend: str
    algorithm: str
    size: int
    density: float
    robots: int
    steps: int
    warmup: int = WARMUP_STEPS
    distribution: str = "uniform"
    webots: str | None = None


def machine() -> str:
    """A one-line description of where the numbers were taken."""
    cpus = os.cpu_count()
    cpu = platform.processor() or platform.machine()
    return f"{cpu}, {cpus} cores, Python {platform.python_version()}"


def bench_world(p: Point, seed: int) -> World:
    """The point's generated world, with start cells for every robot.

    The source's worlds hold at most Lambda robots (c <= 1) in the start block; a larger
    swarm also starts on the free cells nearest the nest, so that the scaling table can go
    beyond c = 1.
    """
    from epuck_swarm.worlds import generate

    from .world import World

    world = generate(p.distribution, p.size, p.density, 0.5, seed)
    if p.robots <= len(world.start_cells):
        return world
    free = np.argwhere(world.items == 0)
    block = {tuple(c) for c in world.start_cells.tolist()}
    sink = {(x, y) for s in world.sinks for x in range(s.x0, s.x1) for y in range(s.y0, s.y1)}
    centre = np.mean([s.centre for s in world.sinks], axis=0)
    extra = [
        c
        for c in free[np.argsort(np.hypot(*(free + 0.5 - centre).T), kind="stable")].tolist()
        if tuple(c) not in block and tuple(c) not in sink
    ]
    need = p.robots - len(block)
    if len(extra) < need:
        from .errors import ConfigError

        raise ConfigError(
            "--robots",
            p.robots,
            f"at most {len(block) + len(extra)} in this world (its free cells)",
        )
    start = np.concatenate([world.start_cells, np.array(extra[:need], dtype=np.int32)])
    return World(items=world.items, sinks=world.sinks, start_cells=start, meta=world.meta)


def point_trial(p: Point, seed: int = 0) -> tuple[Trial, Recorder]:
    """The point's trial (endless, its recorder attached) and the recorder."""
    from .recorder import Recorder
    from .trial import Trial

    params = {"webots": {"script": p.webots}} if p.webots is not None else {}
    spec = RunSpec(
        algorithm=p.algorithm,
        backend=p.backend,
        size=p.size,
        density=p.density,
        steps=10**9,
        params=params,
    )
    recorder = Recorder(spec.record_every)
    trial = Trial.build(
        spec, seed, world=bench_world(p, seed), observers=[recorder], n_robots=p.robots
    )
    return trial, recorder


def run_point(p: Point, seed: int = 0, floor: bool = True) -> dict:
    """Time one point and return its row."""
    from .trial import paced_collector

    t0 = time.perf_counter()
    trial, recorder = point_trial(p, seed)
    setup = time.perf_counter() - t0
    with paced_collector():  # as Trial.run steps
        return _measure(p, trial, recorder, setup, floor)


def _measure(p: Point, trial: Trial, recorder: Recorder, setup: float, floor: bool) -> dict:
    """Warm up, time the window and return the point's row."""
    recorder.start(trial)
    for _ in range(p.warmup):
        trial.step()
    backend = trial.backend
    per_step = (
        cast("ContinuousBackend", backend).engine.physics.ticks_per_step
        if p.backend == "continuous"
        else 1
    )
    timing0 = dict(getattr(backend, "timing", {}))
    bodies = getattr(backend, "bodies", None)
    phys0 = (bodies.substep_seconds, bodies.substeps_done) if bodies is not None else (0.0, 0)
    ctrl0, obs0 = trial.controller_seconds, trial.observer_seconds
    t1, c1 = time.perf_counter(), time.process_time()
    for _ in range(p.steps):
        trial.step()
    wall, cpu = time.perf_counter() - t1, time.process_time() - c1
    ticks = p.steps * per_step
    timing = {k: v - timing0.get(k, 0.0) for k, v in getattr(backend, "timing", {}).items()}
    split = {f"{k}_share": v / wall for k, v in sorted(timing.items())}
    split["controllers_share"] = (trial.controller_seconds - ctrl0) / wall
    split["observers_share"] = (trial.observer_seconds - obs0) / wall
    split["other_share"] = max(0.0, 1.0 - sum(split.values()))
    n = backend.n_robots
    row = {
        "backend": p.backend,
        "algorithm": p.algorithm,
        "size": p.size,
        "density": p.density,
        "robots": n,
        "window_steps": [p.warmup, p.warmup + p.steps],
        "ticks": ticks,
        "steps": p.steps,
        "robot_ticks_per_s": n * ticks / wall,
        "seconds_per_tick": wall / ticks,
        "cpu_seconds": cpu,
        # simulated seconds per second of wall time and of this process's CPU time (the
        # second holds on a machine other processes share)
        "realtime": p.steps * backend.step_seconds / wall if p.backend == "continuous" else None,
        "realtime_cpu": (
            p.steps * backend.step_seconds / cpu if p.backend == "continuous" and cpu else None
        ),
        "setup_seconds": setup,
        "machine": machine(),
        **split,
    }
    if p.backend == "grid":
        row["robot_steps_per_s"] = row["robot_ticks_per_s"]
        row["floor_seconds"] = row["floor_ratio"] = None
        row["substeps_per_tick"] = row["substep_seconds"] = row["overhead_ratio"] = None
    else:
        cb = cast("ContinuousBackend", backend)
        done = cb.bodies.substeps_done - phys0[1]
        row["substeps_per_tick"] = cb.substeps
        row["substep_seconds"] = (cb.bodies.substep_seconds - phys0[0]) / max(done, 1)
        row["overhead_ratio"] = row["seconds_per_tick"] / (cb.substeps * row["substep_seconds"])
        row["floor_seconds"] = row["floor_ratio"] = None
        if floor:
            row["floor_seconds"] = floor_seconds(cb, FLOOR_STEPS)
            row["floor_ratio"] = row["seconds_per_tick"] / row["floor_seconds"]
    return row


#: Checkpoints timed per point by ``bench --checkpoint`` (the median is reported).
CHECKPOINT_REPEATS = 3
#: The checkpoint period the overhead is stated for (the issue's and the docs' example).
CHECKPOINT_EVERY = 500


def checkpoint_point(p: Point, seed: int = 0) -> dict:
    """What a checkpoint of the point's trial costs after its warm-up and window.

    ``write_seconds`` captures the state and writes the file; ``restore_seconds`` reads it
    back and rebuilds the trial, as ``--resume`` does and as a continuous run does after each
    checkpoint (``Trial.checkpoint``). The overhead at every :data:`CHECKPOINT_EVERY` steps
    is what a run pays per checkpoint (the write, and the restore where the run goes on from
    it) over that many of the window's steps.
    """
    import statistics
    import tempfile

    from . import checkpoint
    from .trial import paced_collector

    trial, recorder = point_trial(p, seed)
    with paced_collector():
        recorder.start(trial)
        for _ in range(p.warmup):
            trial.step()
        t0 = time.perf_counter()
        for _ in range(p.steps):
            trial.step()
        per_step = (time.perf_counter() - t0) / p.steps
        writes, restores, sizes = [], [], []
        with tempfile.TemporaryDirectory() as tmp:
            for _ in range(CHECKPOINT_REPEATS):
                t1 = time.perf_counter()
                path, data = checkpoint.save(trial, tmp)
                t2 = time.perf_counter()
                new = checkpoint.continued(trial, checkpoint.parse(data, path))
                t3 = time.perf_counter()
                writes.append(t2 - t1)
                restores.append(t3 - t2)
                sizes.append(path.stat().st_size)
                trial = new
                trial.step()
    write, restore = statistics.median(writes), statistics.median(restores)
    exact = getattr(type(trial.backend), "CHECKPOINT_EXACT", False)  # goes on unrebuilt
    return {
        "backend": p.backend,
        "algorithm": p.algorithm,
        "size": p.size,
        "density": p.density,
        "robots": p.robots,
        "checkpoint_bytes": int(statistics.median(sizes)),
        "write_seconds": write,
        "restore_seconds": restore,
        "seconds_per_step": per_step,
        "overhead_at_every": CHECKPOINT_EVERY,
        "overhead": (write + (0.0 if exact else restore)) / (CHECKPOINT_EVERY * per_step),
        "machine": machine(),
    }


def floor_seconds(backend: ContinuousBackend, steps: int = FLOOR_STEPS) -> float:
    """Seconds of one raw pymunk step of the backend's scene as it is now (the floor)."""
    from .backends.bodies import floor_step_seconds

    items = np.zeros_like(backend.grid_items)
    for cell in backend.bodies.items:  # the touchable items: those the run's space holds
        items.ravel()[cell] = backend.grid_items.ravel()[cell]
    eng = backend.engine
    return floor_step_seconds(
        items,
        backend.cell,
        backend.half,
        eng.body,
        eng.physics,
        backend.poses(),
        backend.tick_seconds,
        steps,
    )
