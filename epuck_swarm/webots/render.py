"""The e-puck camera's image, rendered from the scene one pixel column per camera ray.

A pinhole camera at the e-puck's camera height looks along the heading: pixel column c
looks along bearing atan((w/2 - c - 1/2) / f), f = (w/2) / tan(fov/2) pixels. What that
column's ray meets first (an item, a robot, the wall; ``senses.RobotSenses.rays``) fills
the rows between its foot and its top, f h / z pixels from the horizon for a height h at
depth z, so a nearer object is taller; the wall behind shows above a shorter object; the
rows below the horizon show the floor at the distance each row looks at, dark where a
sink is; the rest is the background. There is no lighting model and no texture: flat
colours by what was met (docs/webots.md, "What differs").
"""

from __future__ import annotations

import math

import numpy as np

from ..contract import Kind
from ..viz.scene import KIND_COLORS

#: The e-puck camera (Webots' E-puck model): pixels and horizontal field of view (rad).
WIDTH, HEIGHT, FOV = 52, 39, 0.84
#: The camera's height above the floor (m): the Webots e-puck model's camera position.
CAMERA_HEIGHT = 0.028
#: Heights of what the camera sees (m): an item is a cube of its side (0.035 m for the
#: default half-cell item), an e-puck 0.05 m high (Webots' guide), the wall 0.1 m (the
#: height of Webots' rectangle arena's walls).
ROBOT_HEIGHT = 0.05
WALL_HEIGHT = 0.1

#: Colours (RGB). Items as in frames and the viewer (``viz.scene.KIND_COLORS``).
ROBOT_COLOR = (60, 150, 90)
WALL_COLOR = (200, 200, 200)
BACKGROUND_COLOR = (25, 25, 35)


def grey(level: float) -> tuple[int, int, int]:
    """The colour of a floor of reflectance ``level`` (0 black, 1 white)."""
    v = int(round(255 * min(max(level, 0.0), 1.0)))
    return (v, v, v)


class Lens:
    """A camera's geometry: its columns' bearings and rows' slopes, computed once.

    Args:
        width: pixels across.
        height: pixels down.
        fov: horizontal field of view (rad).
    """

    def __init__(self, width: int = WIDTH, height: int = HEIGHT, fov: float = FOV):
        self.width, self.height, self.fov = width, height, fov
        self.f = (width / 2.0) / math.tan(fov / 2.0)
        #: Each column's bearing (rad from the heading, left positive): column 0 is leftmost.
        self.bearings = np.arctan((width / 2.0 - np.arange(width) - 0.5) / self.f)
        self.cos = np.cos(self.bearings)
        #: Each row's slope (up positive): row 0 is the top.
        self.slopes = (height / 2.0 - np.arange(height) - 0.5) / self.f
        self.floor_rows = np.flatnonzero(self.slopes < 0)

    def floor_distances(self, camera_height: float, cell: float) -> np.ndarray:
        """``(width, floor rows)`` distance along each column's ray to the floor (cells)."""
        axis = camera_height / -self.slopes[self.floor_rows]  # m along the optical axis
        return axis[None, :] / self.cos[:, None] / cell


def render(
    lens: Lens,
    kind: np.ndarray,
    t: np.ndarray,
    wall: np.ndarray,
    floor: np.ndarray,
    cell: float,
    item_height: float,
    floor_color: tuple[int, int, int],
    sink_color: tuple[int, int, int],
) -> np.ndarray:
    """The ``(height, width, 4)`` BGRA image of one camera's rays.

    Args:
        lens: the camera.
        kind: ``(width,)`` Kind value each column's ray met first (``NOTHING``: none).
        t: ``(width,)`` its distance from the robot's centre (cells).
        wall: ``(width,)`` the wall's distance along each ray (cells).
        floor: ``(width, floor rows)`` the sink Kind (0: bare floor) where each floor row
            meets the floor (:meth:`Lens.floor_distances`).
        cell: metres per cell.
        item_height: an item's height (m).
        floor_color: the bare floor's colour (RGB).
        sink_color: a sink's floor colour (RGB).
    """
    h, w = lens.height, lens.width
    rgb = np.empty((h, w, 3), dtype=np.uint8)
    rgb[...] = BACKGROUND_COLOR
    slopes = lens.slopes[:, None]
    floor_rgb = np.where((floor != 0)[..., None], np.array(sink_color), np.array(floor_color))
    rgb[lens.floor_rows] = floor_rgb.transpose(1, 0, 2).astype(np.uint8)
    # the wall behind, then what the ray met first in front of it
    z_wall = np.maximum(wall * cell * lens.cos, 1e-9)[None, :]
    on_wall = (slopes >= -CAMERA_HEIGHT / z_wall) & (
        slopes <= (WALL_HEIGHT - CAMERA_HEIGHT) / z_wall
    )
    rgb[on_wall] = WALL_COLOR
    tops = np.select(
        [kind == int(Kind.ROBOT), kind == int(Kind.WALL)],
        [ROBOT_HEIGHT, WALL_HEIGHT],
        item_height,
    )
    met = (kind != int(Kind.NOTHING)) & (kind != int(Kind.WALL)) & np.isfinite(t)
    z = np.where(met, np.maximum(t * cell * lens.cos, 1e-9), np.inf)[None, :]
    on_object = (
        met[None, :] & (slopes >= -CAMERA_HEIGHT / z) & (slopes <= (tops - CAMERA_HEIGHT) / z)
    )
    colors = np.zeros((w, 3), dtype=np.uint8)
    for k, c in ((Kind.P, KIND_COLORS[Kind.P]), (Kind.NP, KIND_COLORS[Kind.NP])):
        colors[kind == int(k)] = c
    colors[kind == int(Kind.ROBOT)] = ROBOT_COLOR
    rows, cols = np.nonzero(on_object)
    rgb[rows, cols] = colors[cols]
    bgra = np.empty((h, w, 4), dtype=np.uint8)
    bgra[..., 0] = rgb[..., 2]
    bgra[..., 1] = rgb[..., 1]
    bgra[..., 2] = rgb[..., 0]
    bgra[..., 3] = 255
    return bgra
