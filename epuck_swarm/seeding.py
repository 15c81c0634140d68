"""Seeds: every random draw of a run comes from generators derived from its one seed.

A run's seed is split into independent, named streams with ``SeedSequence`` so that adding a
draw in one part (say the world generator) never shifts the draws of another (the robots).
"""

from __future__ import annotations

import numpy as np

from .errors import ConfigError
from .state import GENERATOR, RAGGED, Field

#: Stream ids; fixed forever so that a seed means the same run in every version.
WORLD = 0
SWARM = 1
BACKEND = 2
ROBOTS = 3
FAULTS = 4
#: A design's sample of its configurations (seeded by the design's base seed).
SAMPLE = 5

MAX_SEED = 2**63 - 1


def check_seed(seed: object, field: str = "--seed") -> int:
    """Validate a seed: a non-negative integer below 2**63."""
    if (
        not isinstance(seed, int | np.integer)
        or isinstance(seed, bool)
        or not 0 <= seed <= MAX_SEED
    ):
        raise ConfigError(field, seed, f"an integer in [0, {MAX_SEED}]")
    return int(seed)


def stream(seed: int, which: int) -> np.random.Generator:
    """The generator of one named stream of a run."""
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence([check_seed(seed), which])))


def robot_streams(seed: int, n: int) -> list[np.random.Generator]:
    """One independent generator per robot, so a robot's draws do not depend on the others'."""
    children = np.random.SeedSequence([check_seed(seed), ROBOTS]).spawn(n)
    return [np.random.Generator(np.random.PCG64(c)) for c in children]


class UniformDraws:
    """A robot's uniform [0, 1) draws, taken from its generator in blocks.

    Controllers draw one or two numbers at a time, and a scalar ``Generator.uniform`` call
    costs about 3 us here (``random()`` about 0.9 us), more than the rest of a grid robot's
    step. Drawing ``block`` numbers at once and handing them out one by one costs about
    0.15 us per number. ``Generator.random(k)`` yields the same doubles as ``k`` scalar
    calls, in the same order, so the block size changes no result.

    Args:
        rng: the robot's own generator (the only source of its draws).
        block: how many numbers to draw at once.
    """

    __slots__ = ("_rng", "_block", "_buffer")

    def __init__(self, rng: np.random.Generator, block: int = 64):
        self._rng = rng
        self._block = block
        self._buffer: list[float] = []

    @staticmethod
    def saved(attr: str = "draw", name: str = "draw") -> tuple[Field, Field]:
        """What a checkpoint saves of the draws held at ``attr`` (``epuck_swarm.state``).

        The generator's state and the block's unused numbers, as ``<name>_rng`` and
        ``<name>_buffer``: a controller that holds a UniformDraws lists these in its
        ``CHECKPOINT_STATE``.
        """
        return (
            Field(f"{name}_rng", GENERATOR, attr=f"{attr}._rng"),
            Field(f"{name}_buffer", "float64", (RAGGED,), attr=f"{attr}._buffer"),
        )

    def __call__(self) -> float:
        """The next draw in [0, 1)."""
        buffer = self._buffer
        if not buffer:
            buffer.extend(reversed(self._rng.random(self._block).tolist()))
        return buffer.pop()
