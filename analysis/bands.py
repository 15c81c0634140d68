"""The bands ``epuck-swarm show`` can draw around a mean (no pandas: the CLI's parser reads it)."""

from __future__ import annotations

#: The bands around the mean: one standard deviation of the runs, the 95 % confidence
#: interval of the mean (Student's t), the runs' range, or none.
BANDS = {
    "sd": "mean ± 1 SD of runs",
    "ci95": "mean and its 95 % CI",
    "range": "mean, band from min to max of runs",
    "none": "mean of runs",
}
