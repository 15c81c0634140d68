"""Backends give controllers a body. Both implement :class:`Backend`.

``continuous`` is the pymunk world (the only module that imports pymunk); ``grid`` is the
discretisation adapter that runs the same controllers on the source's grid world.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np

from ..config import Engine
from ..contract import Action, Kind, Perception
from ..errors import ConfigError
from ..rules import ItemLedger
from ..world import World

BACKENDS = ("continuous", "grid")
#: The backends a cross-validation compares, the reference (the source's grid) first.
PAIRED = ("grid", "continuous")


class Backend(Protocol):
    """The body of a swarm in one world.

    Attributes:
        ledger: the item accounting (shared task rules).
        n_robots: swarm size.
        step_seconds: continuous seconds per source step (1.0 on the grid, which has no
            physical time; stated in every result).
        disabled: ``(n,)`` bool, the robots destroyed so far.
    """

    ledger: ItemLedger
    n_robots: int
    step_seconds: float
    disabled: np.ndarray

    def sense(self) -> list[Perception | None]:
        """Every robot's Perception for this step (index = robot id; None if destroyed)."""
        ...

    def step(self, actions: Sequence[Action]) -> None:
        """Carry out one step of actions (grips, releases, broadcasts, then motion).

        A destroyed robot's action is ignored (one action per robot, destroyed included).
        """
        ...

    def disable(self, ids: Sequence[int]) -> None:
        """Destroy robots: no Perception, no motion from now on; indices stay the same.

        The wreck stays in the arena as an obstacle; an item it carried goes back to the
        lattice next to it (``ItemLedger.lose_carried``), so items stay conserved.
        """
        ...

    def poses(self) -> np.ndarray:
        """``(n, 3)`` true x, y (cells) and heading (rad) of every robot, for observers."""
        ...

    def carried(self) -> np.ndarray:
        """``(n,)`` Kind value of the item each robot carries (0 for none)."""
        ...

    def lattice(self) -> np.ndarray:
        """The current ``(size, size)`` item lattice (read-only view)."""
        ...

    def world_counts(self) -> dict[Kind, int]:
        """Items of each kind still on the lattice, counted from the backend's own state."""
        ...


def make_backend(
    name: str,
    world: World,
    engine: Engine,
    n_robots: int,
    seed: int,
    senses: tuple[str, ...] = (),
) -> Backend:
    """Build a backend by name; the robots take start cells drawn from ``seed``.

    ``senses`` are the senses beyond the Perception's fields the controllers read
    (``ControllerSpec.senses``): only the continuous body measures them.
    """
    if name == "continuous":
        from .continuous import ContinuousBackend

        return ContinuousBackend(world, engine, n_robots, seed, senses)
    if senses:
        raise ConfigError(
            "--backend", name, f"continuous (the controller reads {', '.join(senses)})"
        )
    if name == "grid":
        from .grid import GridBackend

        return GridBackend(world, engine, n_robots, seed)
    raise ConfigError("--backend", name, ", ".join(BACKENDS))
