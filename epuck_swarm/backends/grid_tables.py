"""Lookup tables of the grid backend, computed once per configuration.

Everything a grid robot senses is a function of a fixed neighbourhood of cells around it and
of its heading, which on the grid is one of the 8 neighbour directions. So the geometry is
precomputed here once (ray offsets, camera offsets, line-of-sight blockers, bearings), and the
per-step sensing (:mod:`.grid_kernels`) is a few compiled passes of gathers over all robots
at once, plus table lookups of ready-made :class:`~epuck_swarm.contract.Detection` objects.

Directions are numbered ``q = 0..7`` counter-clockwise from east, ``q * 45`` degrees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..angles import wrap_array
from ..config import Sensors
from ..contract import PROXIMITY_BEARINGS, Detection, Kind
from . import grid_kernels

#: The 8 neighbour offsets (dx, dy), counter-clockwise from east.
DIRECTIONS = np.array(
    [(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1)], dtype=np.int64
)
N_DIR = 8
#: Angle of each direction (rad).
DIR_ANGLES = np.arange(N_DIR) * (math.pi / 4)
#: Length of one step along each direction (cells): 1 orthogonally, sqrt 2 diagonally.
STEP_LENGTH = np.hypot(DIRECTIONS[:, 0], DIRECTIONS[:, 1]).astype(float)

#: Grid direction (relative to the heading) that each distance sensor reads. The sensors are
#: equally spaced every 45 degrees (algorithms.md §2), so sensor j reads neighbour direction j
#: exactly: the source's "k_j from the 8 directions".
SENSOR_DIRECTIONS = np.array(
    [int(round(b / (math.pi / 4))) % N_DIR for b in PROXIMITY_BEARINGS], dtype=np.int64
)

#: Kinds the camera reports (walls block the view but are not detections).
CAMERA_KINDS = (Kind.P, Kind.NP, Kind.ROBOT)

#: Slack for a distance or angle exactly on a range limit (cells or rad): a cell at exactly the
#: camera range, or exactly on the edge of the field of view, counts as inside.
EDGE_EPS = 1e-9

#: Points sampled per cell of a sight line to find the cells it passes through; 64 resolves
#: every cell crossing of a line up to the camera range without touching corner-only cells.
SIGHT_SAMPLES_PER_CELL = 64


def scan_steps(sensors: Sensors, depth: float) -> int:
    """How many cells a directional scan must look along each direction.

    An obstacle ``s`` steps away leaves a gap of ``s - 1`` step lengths between the robot's
    cell and its own, and a reading falls to 0 once the gap reaches the range, so
    ``ceil(range)`` steps cover every non-zero reading of both the distance sensors and the
    flocking-attractor clarity (depth eta).
    """
    return max(1, math.ceil(max(sensors.proximity_range, depth)))


def linear_reading(hit_steps: np.ndarray, reach: float) -> np.ndarray:
    """Readings in [0, 1] for obstacles ``hit_steps`` cells away along each direction.

    Args:
        hit_steps: ``(n, 8)`` steps to the first obstacle per absolute direction (0 = none).
        reach: the range at which the reading has fallen to 0 (cells, from the body's cell).

    1 when the obstacle is adjacent (touching), falling linearly with the gap between the two
    cells (``(steps - 1)`` step lengths, so diagonals fall faster) to 0 at ``reach``.
    """
    gap = (hit_steps - 1) * STEP_LENGTH
    k = np.clip(1.0 - gap / reach, 0.0, 1.0)
    k[hit_steps == 0] = 0.0
    return k


def reading_table(reach: float, steps: int) -> np.ndarray:
    """``(8, steps + 1)``: :func:`linear_reading` of an obstacle ``s`` steps along ``q``.

    Index ``[q, s]``; column 0 (nothing within the scan) is 0. Readings looked up from it
    equal :func:`linear_reading`'s, bit for bit.
    """
    s = np.repeat(np.arange(steps + 1)[:, None], N_DIR, axis=1)  # (steps + 1, 8)
    return np.ascontiguousarray(linear_reading(s, reach).T)


def _cells_on_segment(dx: int, dy: int) -> set[tuple[int, int]]:
    """Cells whose interior the segment from (0, 0)'s centre to (dx, dy)'s centre crosses."""
    n = max(2, int(math.ceil(math.hypot(dx, dy) * SIGHT_SAMPLES_PER_CELL)))
    t = (np.arange(n) + 0.5) / n
    xs = np.floor(0.5 + t * dx).astype(int)
    ys = np.floor(0.5 + t * dy).astype(int)
    cells = set(zip(xs.tolist(), ys.tolist(), strict=True))
    cells.discard((0, 0))
    cells.discard((dx, dy))
    return cells


@dataclass(frozen=True, eq=False)
class GridTables:
    """The precomputed geometry for one sensor configuration and padded-grid width.

    Attributes:
        pad: wall cells around the arena in the padded occupancy grid (covers every offset).
        width: side of the padded grid.
        steps: cells looked at along each direction (:func:`scan_steps`).
        ray_offsets: ``(8, steps)`` flat offsets of the scanned cells, nearest first.
        neighbour_offsets: ``(8,)`` flat offsets of the 8 neighbours.
        camera_offsets: ``(m,)`` flat offsets of the cells within camera range, nearest first.
        sight_start: ``(m + 1,)`` where each camera cell's sight line starts in
            ``sight_cells``.
        sight_cells: the camera cells (indices into ``camera_offsets``) that lie on each
            cell's sight line, cell ``j``'s at ``sight_start[j]:sight_start[j + 1]``.
        camera_fov: ``(8, m)`` whether cell ``j`` is inside the field of view at heading ``q``
            (all True for the source's 360-degree camera).
        detections: flat table of Detection objects, index
            ``(heading * m + j) * 3 + (kind - 1)``.
        proximity_reading: ``(8, steps + 1)`` distance-sensor readings (:func:`reading_table`
            at ``sensors.proximity_range``).
        clarity_reading: ``(8, steps + 1)`` flocking-attractor clarity kappa (at depth eta).
    """

    pad: int
    width: int
    steps: int
    ray_offsets: np.ndarray
    neighbour_offsets: np.ndarray
    camera_offsets: np.ndarray
    sight_start: np.ndarray
    sight_cells: np.ndarray
    camera_fov: np.ndarray
    detections: np.ndarray
    proximity_reading: np.ndarray
    clarity_reading: np.ndarray

    def cells(self, loc: np.ndarray) -> np.ndarray:
        """``(n, 2)`` arena cells (x, y) of flat padded-grid indices ``loc``."""
        return grid_kernels.cells(np.asarray(loc, dtype=np.int64), self.width, self.pad)

    @classmethod
    def build(cls, size: int, sensors: Sensors, depth: float) -> GridTables:
        """Tables for a ``size`` arena with these sensors and avoidance depth."""
        steps = scan_steps(sensors, depth)
        reach = int(math.floor(sensors.camera_range))
        pad = max(steps, reach, 1)
        width = size + 2 * pad
        flat = DIRECTIONS[:, 0] * width + DIRECTIONS[:, 1]
        ray = flat[:, None] * np.arange(1, steps + 1)[None, :]
        cam = [
            (dx, dy)
            for dx in range(-reach, reach + 1)
            for dy in range(-reach, reach + 1)
            if (dx, dy) != (0, 0) and math.hypot(dx, dy) <= sensors.camera_range + EDGE_EPS
        ]
        cam.sort(key=lambda c: (math.hypot(*c), math.atan2(c[1], c[0]) % (2 * math.pi)))
        m = len(cam)
        index = {c: j for j, c in enumerate(cam)}
        blockers = np.zeros((m, m), dtype=bool)
        for j, (dx, dy) in enumerate(cam):
            for cell in _cells_on_segment(dx, dy):
                blockers[j, index[cell]] = True
        cam_arr = np.array(cam, dtype=np.int64).reshape(m, 2)
        angles = np.arctan2(cam_arr[:, 1], cam_arr[:, 0])
        dist = np.hypot(cam_arr[:, 0], cam_arr[:, 1])
        bearings = wrap_array(angles[None, :] - DIR_ANGLES[:, None])  # (8, m)
        fov = np.abs(bearings) <= sensors.camera_fov / 2 + EDGE_EPS
        dets = np.empty(N_DIR * m * len(CAMERA_KINDS), dtype=object)
        for q in range(N_DIR):
            for j in range(m):
                for k, kind in enumerate(CAMERA_KINDS):
                    dets[(q * m + j) * len(CAMERA_KINDS) + k] = Detection(
                        kind, float(bearings[q, j]), float(dist[j])
                    )
        return cls(
            pad=pad,
            width=width,
            steps=steps,
            ray_offsets=ray,
            neighbour_offsets=flat,
            camera_offsets=cam_arr[:, 0] * width + cam_arr[:, 1],
            sight_start=np.concatenate([[0], np.cumsum(blockers.sum(axis=1))]).astype(np.int64),
            sight_cells=np.nonzero(blockers)[1].astype(np.int64),
            camera_fov=fov,
            detections=dets,
            proximity_reading=reading_table(sensors.proximity_range, steps),
            clarity_reading=reading_table(depth, steps),
        )
