"""Small real worlds built by hand for backend tests."""

from __future__ import annotations

import numpy as np

from epuck_swarm.config import Engine
from epuck_swarm.world import World, nest_layout


def hand_world(size: int, items: dict[tuple[int, int], int] | None = None) -> World:
    """A world of ``size`` with items only where given ({(x, y): kind})."""
    sinks, start = nest_layout(size)
    grid = np.zeros((size, size), dtype=np.int8)
    for (x, y), k in (items or {}).items():
        grid[x, y] = k
    return World(items=grid, sinks=sinks, start_cells=start)


def place(backend, i: int, x: float, y: float, theta: float) -> None:
    """Put robot i at (x, y) cells with heading theta, resetting its odometry there."""
    backend.place_robot(i, x, y, theta)


def engine(**physics) -> Engine:
    """An Engine with some physics fields changed."""
    from epuck_swarm.config import engine_with

    return engine_with({"physics": physics} if physics else {})
