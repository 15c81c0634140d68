"""The time mapping checked against the bodies: cells a robot covers per source step.

The continuous backend maps one source step to ``physics.step_cells`` cells at cruise speed
(:meth:`~epuck_swarm.config.Engine.step_seconds`). Whether a step then means the same on
both backends is an empirical question: turning, braking and queuing slow a body down, and a
grid robot moves diagonally as often as straight. This measures the path length per step of
robots that asked to move, in three situations, on either backend:

- ``open``: naive robots random-walking over an empty floor;
- ``corridor``: a loaded robot homing down a straight corridor one cell wide;
- ``nest``: loaded robots within ``NEST_RADIUS`` cells of the sinks in scenario B (honey
  bee, 50 robots), over steps ``NEST_WINDOW``: the crowd at the nest.

And one measure of progress rather than path: ``dense``, how much nearer its sink a loaded
robot gets per step in a half-full world (``DENSE``), farther than ``DENSE_FAR`` from the
sinks. There the grid's diagonal moves between two items (``grid.cut_corners``) are ways a
body cannot take, which the cross-validation found to be the largest difference between the
bodies (docs/cross-validation.md); the grid is measured with and without them.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from .contract import Action, Kind
from .runspec import RunSpec
from .trial import Trial
from .world import World, nest_layout

if TYPE_CHECKING:
    from .backends.continuous import ContinuousBackend

#: Loaded robots this close to the middle between the sinks count as "at the nest" (cells).
NEST_RADIUS = 8.0
#: The corridor robot's time is taken until its centre is this far from the sink wall (cells):
#: the corridor's mouth, before the nest.
CORRIDOR_EXIT = 3.5
#: The steps of scenario B whose crowd at the nest is measured: after the start block has
#: emptied, while the swarm clears the ground next to the sinks.
NEST_WINDOW = (100, 400)


#: The half-full world of ``dense``: the cross-validation design's (designs/crossval.toml).
DENSE: dict[str, Any] = {
    "algorithm": "desert_ant",
    "size": 50,
    "density": 0.5,
    "ratio": 0.5,
    "distribution": "uniform",
    "tau": 0.8,
    "swarm_density": 0.5,
}
#: The steps of ``dense``: after the start block has emptied, before the near ground is bare.
DENSE_WINDOW = (100, 600)
#: ``dense`` counts loaded robots farther than this from their sink (cells): the way home,
#: not the queue at the nest (which ``nest`` measures).
DENSE_FAR = 6.0
#: The row ``measure`` adds: the grid without its corner cuts.
GRID_NO_CORNER_CUTS = "grid, cut_corners = false"


def describe_step(backend: str, step_seconds: float, config: dict) -> str:
    """What one source step means on ``backend``, from a run's resolved configuration."""
    if backend == "grid":
        return "grid: one step = one cell move (the source's unit)"
    phys = config["physics"]
    if phys.get("tick_seconds", 0) > 0:
        return (
            f"continuous: one step = {phys['ticks_per_step']} ticks of "
            f"{phys['tick_seconds'] * 1000:g} ms = {step_seconds:.3f} s; a tick is one basic "
            "time step of the Webots controller, which decides every tick"
        )
    return (
        f"continuous: one step = {step_seconds:.3f} s, the time an e-puck needs to cover "
        f"{phys['step_cells']:.3f} cells ({config['cell_size']} m each, the mean length "
        f"of a grid move when step_cells is its default) at cruise speed "
        f"{phys['cruise_speed']} m/s"
    )


def _path_per_step(trial: Trial, steps: int, keep=None) -> float:
    """Mean distance per step (cells) of the robots that asked to move (and ``keep``)."""
    b = trial.backend
    prev = np.asarray(b.poses())[:, :2].copy()
    total, count = 0.0, 0
    for _ in range(steps):
        trial.step()
        xy = np.asarray(b.poses())[:, :2]
        asked = np.array([a.heading is not None and a.speed > 0 for a in trial.actions])
        if keep is not None:
            asked &= keep(trial, prev)
        moved = np.hypot(*(xy - prev).T)
        total += float(moved[asked].sum())
        count += int(asked.sum())
        prev = xy.copy()
    return total / count if count else float("nan")


def open_floor(backend: str, seed: int = 1) -> float:
    """Naive robots random-walking over a floor with no items near them."""
    size = 100
    sinks, start = nest_layout(size)
    items = np.zeros((size, size), dtype=np.int8)
    items[size - 1, size - 1] = Kind.P  # one far item, so the world has items at all
    world = World(items=items, sinks=sinks, start_cells=start)
    spec = RunSpec(algorithm="naive", backend=backend, size=size, swarm_density=0.1, steps=300)
    trial = Trial.build(spec, seed, world=world)
    for _ in range(50):  # leave the start block
        trial.step()
    return _path_per_step(trial, 200)


def corridor(backend: str, length: int = 30) -> float:
    """A robot with an item homing down a corridor one cell wide, ``length`` cells long."""
    size = length + 10
    sinks, start = nest_layout(size)
    x = sinks[0].x0  # the corridor runs north from the P sink's first column
    items = np.full((size, size), Kind.NP, dtype=np.int8)
    items[:, :3] = 0  # the nest row and the start block stay free
    items[x, : length + 3] = 0
    items[x, length + 3] = Kind.P  # the item the robot picks up at the corridor's end
    keep_start = {tuple(c) for c in start.tolist() if items[c[0], c[1]] == 0}
    world = World(
        items=items, sinks=sinks, start_cells=np.array(sorted(keep_start), dtype=np.int32)
    )
    spec = RunSpec(
        algorithm="naive", backend=backend, size=size, swarm_density=1 / size, steps=10_000
    )
    trial = Trial.build(spec, 0, world=world)
    _place_at(trial, x, length + 2)
    trial.backend.step([Action(heading=None, grip=Kind.P)])
    if not trial.backend.carried()[0]:
        raise RuntimeError("the corridor robot could not grip its item")
    b = trial.backend
    y0, y1 = b.poses()[0, 1], CORRIDOR_EXIT
    for step in range(1, 10 * length):
        trial.step()
        if b.poses()[0, 1] <= y1:
            return (y0 - y1) / step  # straight down the corridor
    return float("nan")


def _place_at(trial: Trial, x: int, y: int) -> None:
    """Put robot 0 on cell (x, y), facing north (the corridor's dead end)."""
    b = trial.backend
    if hasattr(b, "place"):  # the grid
        b.place(np.array([(x, y)]), [2])
        return
    cast("ContinuousBackend", b).place_robot(0, x + 0.5, y + 0.5, math.pi / 2)


def nest(backend: str, seed: int = 1) -> float:
    """Loaded robots near the sinks in scenario B (the crowd at the nest)."""
    from epuck_swarm.worlds.scenario import SCENARIO_DIR, load_scenario

    sc = load_scenario(SCENARIO_DIR / "scenario_b.toml")
    spec = RunSpec(**(dict(sc.spec) | {"backend": backend, "steps": NEST_WINDOW[1]}))
    trial = Trial.build(spec, seed)
    lo, hi = NEST_WINDOW
    for _ in range(lo):
        trial.step()
    centre = np.mean([s.centre for s in trial.world.sinks], axis=0)

    def near_and_loaded(tr: Trial, xy: np.ndarray) -> np.ndarray:
        return (np.hypot(*(xy - centre).T) < NEST_RADIUS) & (tr.backend.carried() != 0)

    return _path_per_step(trial, hi - lo, near_and_loaded)


def dense(backend: str, seed: int = 7, params: dict | None = None) -> float:
    """Progress towards its sink per step (cells) of a loaded robot far out in ``DENSE``."""
    spec = RunSpec(**DENSE, backend=backend, steps=DENSE_WINDOW[1], params=params or {})
    trial = Trial.build(spec, seed)
    b = trial.backend
    sinks = {k: np.array(trial.world.sink(k).centre) for k in (Kind.P, Kind.NP)}
    lo, hi = DENSE_WINDOW
    for _ in range(lo):
        trial.step()
    total, count = 0.0, 0
    prev = np.asarray(b.poses())[:, :2].copy()
    for _ in range(hi - lo):
        held = np.asarray(b.carried()).copy()
        trial.step()
        xy = np.asarray(b.poses())[:, :2]
        still = np.asarray(b.carried())
        for i in np.flatnonzero(held):
            home = sinks[Kind(int(held[i]))]
            before = float(np.hypot(*(prev[i] - home)))
            if before > DENSE_FAR and still[i] == held[i]:
                total += before - float(np.hypot(*(xy[i] - home)))
                count += 1
        prev = xy.copy()
    return total / count if count else float("nan")


def measure(backends=("grid", "continuous")) -> list[dict]:
    """One row per backend: cells per step in the open, in a corridor, at the nest, home.

    ``dense`` (the progress home in a half-full world) has a further row: the grid without
    its corner cuts.
    """
    rows = []
    for backend in backends:
        spec = RunSpec(backend=backend)
        rows.append(
            {
                "backend": backend,
                "step_seconds": spec.engine().step_seconds(0.07)
                if backend == "continuous"
                else None,
                "open": open_floor(backend),
                "corridor": corridor(backend),
                "nest": nest(backend),
                "dense": dense(backend),
            }
        )
    if "grid" in backends:
        rows.append(
            {
                "backend": GRID_NO_CORNER_CUTS,
                "step_seconds": None,
                "open": None,
                "corridor": None,
                "nest": None,
                "dense": dense("grid", params={"grid": {"cut_corners": False}}),
            }
        )
    return rows
