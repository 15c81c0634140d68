"""The uniform distribution (the source's control): P, then NP, on uniformly random free cells."""

from __future__ import annotations

import math

import numpy as np

from epuck_swarm.contract import Kind

from . import register

#: Slack for floating-point r * N just below a whole number (0.33 * 300 = 98.99999...).
_EPS = 1e-9


@register("uniform")
def uniform(
    size: int, n: int, ratio: float, rng: np.random.Generator, free: np.ndarray
) -> np.ndarray:
    """Place P = floor(rN) items, then NP = ceil((1 - r)N), uniformly without replacement.

    Sampling without replacement is the exact distribution of the source's "retry until an
    empty cell" loop, without the loop.
    """
    n_p = math.floor(ratio * n + _EPS)
    cells = np.flatnonzero(free.ravel())
    chosen = rng.choice(cells, size=n, replace=False)
    items = np.zeros(size * size, dtype=np.int8)
    items[chosen[:n_p]] = Kind.P
    items[chosen[n_p:]] = Kind.NP
    return items.reshape(size, size)
