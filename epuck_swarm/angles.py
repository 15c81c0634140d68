"""Angles folded into [-pi, pi): one formula for a float and for an array of them.

Both compute ``(a + pi) % (2 pi) - pi`` (Python's and numpy's ``%`` take the sign of the
divisor), so a float and the same value in an array fold to the same bits.
"""

from __future__ import annotations

import math

import numpy as np

TAU = 2.0 * math.pi


def wrap(angle: float) -> float:
    """An angle folded into [-pi, pi)."""
    return (angle + math.pi) % TAU - math.pi


def wrap_array(a: np.ndarray) -> np.ndarray:
    """Angles folded into [-pi, pi), element by element."""
    return (a + math.pi) % TAU - math.pi
