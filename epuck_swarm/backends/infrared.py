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

from ..config import EPUCK_IR_TABLE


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
        counts = self.counts((1.0 - k) * reach_m, rng.standard_normal(k.shape))
        return counts, 1.0 - self.gap(counts) / reach_m
