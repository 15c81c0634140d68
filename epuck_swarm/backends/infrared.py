"""The e-puck's infrared distance sensors: a gap becomes a noisy ADC count, and back.

A real e-puck's sensor reports a count that falls steeply and non-linearly with the distance
to what reflects its light (``config.EPUCK_IR_TABLE``, Webots' model of it), with Gaussian
noise whose size depends on the distance. A controller written for the real robot reads the
counts (``Perception.proximity_raw``); the thesis's controllers read k in [0, 1], which an
e-puck programmer gets by calibrating: reading the gap back from the count through the same
curve. So k carries the sensor's noise and its loss of resolution at the far end, where a
few counts span a centimetre.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..config import EPUCK_IR_TABLE


@njit(cache=True, nogil=True)
def _interp(x, xp, fp):  # pragma: no cover
    """``np.interp(x, xp, fp)`` for one value, computed as numpy computes it (same bits)."""
    n = xp.shape[0]
    if x != x:
        return x
    if x < xp[0]:
        return fp[0]
    if x > xp[n - 1]:
        return fp[n - 1]
    lo, hi = 0, n - 1  # xp[lo] <= x <= xp[hi]
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if xp[mid] <= x:
            lo = mid
        else:
            hi = mid
    j = n - 1 if x == xp[n - 1] else lo
    if j == n - 1 or xp[j] == x:
        return fp[j]
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    y = slope * (x - xp[j]) + fp[j]
    if y != y:
        y = slope * (x - xp[j + 1]) + fp[j + 1]
        if y != y and fp[j] == fp[j + 1]:
            y = fp[j]
    return y


@njit(cache=True, nogil=True)
def _read(k, reach_m, normal, distance, count, sd, full, count_up, distance_up, counts, out_k):
    """:meth:`InfraredResponse.read` over every reading (``normal``: the noise's draws)."""
    for i in range(k.shape[0]):
        for j in range(k.shape[1]):
            gap = (1.0 - k[i, j]) * reach_m
            mean = _interp(gap, distance, count)
            noisy = mean * (1.0 + _interp(gap, distance, sd) * normal[i, j])
            c = min(max(noisy, 0.0), full)
            counts[i, j] = c
            out_k[i, j] = 1.0 - _interp(c, count_up, distance_up) / reach_m


class InfraredResponse:
    """The response curve of ``table`` for sensors reaching ``reach`` cells of ``cell`` m.

    Args:
        cell: metres per cell.
        table: rows of (distance m, count, relative sd), distances increasing and counts
            decreasing (:data:`~epuck_swarm.config.EPUCK_IR_TABLE`).
    """

    def __init__(self, cell: float, table: tuple[tuple[float, float, float], ...] = EPUCK_IR_TABLE):
        rows = np.asarray(table, dtype=np.float64)
        self.distance, self.count, self.sd = rows[:, 0], rows[:, 1], rows[:, 2]
        if (np.diff(self.distance) <= 0).any() or (np.diff(self.count) >= 0).any():
            raise ValueError("an infrared table's distances must rise and its counts fall")
        self.cell = cell
        #: The farthest gap the curve tells apart (m): beyond it the count is the ambient one.
        self.end = float(self.distance[-1])
        self.full_scale = float(self.count[0])
        self._count_up = np.ascontiguousarray(self.count[::-1])
        self._distance_up = np.ascontiguousarray(self.distance[::-1])

    def counts(self, gap: np.ndarray, normal: np.ndarray | None = None) -> np.ndarray:
        """The counts for gaps of ``gap`` m, with ``normal`` standard normal draws as noise."""
        mean = np.interp(gap, self.distance, self.count)
        if normal is None:
            return mean
        noisy = mean * (1.0 + np.interp(gap, self.distance, self.sd) * normal)
        return np.clip(noisy, 0.0, self.full_scale)

    def gap(self, counts: np.ndarray) -> np.ndarray:
        """The gap (m) the curve gives for ``counts``: the calibration, end included."""
        return np.interp(counts, self.count[::-1], self.distance[::-1])

    def read(
        self, k: np.ndarray, reach: float, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray]:
        """Noisy counts and their calibrated k for the true readings ``k`` over ``reach`` cells.

        ``k = 1 - g / reach`` is what a noiseless linear sensor reads for the gap g (cells);
        0 (nothing within reach) is the ambient count at the curve's end.
        """
        reach_m = reach * self.cell
        normal = rng.standard_normal(k.shape)
        counts, out = np.empty(k.shape), np.empty(k.shape)
        _read(
            np.ascontiguousarray(k, dtype=np.float64),
            float(reach_m),
            normal,
            self.distance,
            self.count,
            self.sd,
            self.full_scale,
            self._count_up,
            self._distance_up,
            counts,
            out,
        )
        return counts, out
