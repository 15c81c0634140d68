"""Continuous sensing for all robots at once: clearance fan, distance sensors, camera, gripper.

Pure numpy over the robots' true poses, the item lattice and the circles of robots and
carried items; all lengths in cells. The continuous backend calls it; tests check it against
analytic geometry.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, overload

import numpy as np
from scipy.spatial import cKDTree

from ..contract import Kind
from . import kernels
from .raycast import march_lattice, walls

#: Lateral offsets of the parallel rays that sweep the robot's disc, as fractions of its
#: radius: with items of half a cell (the radius) no item can fall between them.
SWEEP_OFFSETS = (0.0, -0.8, 0.8)


@dataclass
class Scene:
    """What the sensors look at this instant (cells, radians).

    Attributes:
        lattice: ``(size, size)`` item kinds.
        half: half the side of an item square.
        x, y, theta: true poses of the robots.
        radius: robot radius.
        circles: ``(m, 3)`` x, y, radius of every body a ray can hit other than items and
            walls: the robots first (row i = robot i), then carried items.
        owner: ``(m,)`` the robot each circle belongs to.
    """

    lattice: np.ndarray
    half: float
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    radius: float
    circles: np.ndarray
    owner: np.ndarray
    neighbours: int = 16
    _knn: dict = field(default_factory=dict, repr=False)

    def near(self, reach: float) -> tuple[np.ndarray, np.ndarray]:
        """The ``neighbours`` nearest bodies of each robot within ``reach``, not its own.

        Nearer bodies occlude farther ones, so the nearest few decide every ray in a crowd;
        a fixed count keeps the cost per robot flat however dense the swarm.

        Returns:
            ``(j, ok)`` each ``(n, neighbours)``: circle indices and which are real.
        """
        if reach not in self._knn:
            n = self.x.shape[0]
            m = len(self.circles)
            want = min(self.neighbours + 2, m)  # room for the robot itself and its item
            if want == 0 or m < 2:
                self._knn[reach] = (np.zeros((n, 0), dtype=np.int64), np.zeros((n, 0), bool))
            else:
                tree = cKDTree(self.circles[:, :2])
                _, j = tree.query(
                    np.column_stack([self.x, self.y]), k=want, distance_upper_bound=reach
                )
                j = j.reshape(n, want)
                ok = j < m
                jj = np.where(ok, j, 0)
                ok &= self.owner[jj] != np.arange(n)[:, None]
                # Keep the first `neighbours` real ones per row (query sorts by distance).
                rank = np.cumsum(ok, axis=1)
                ok &= rank <= self.neighbours
                self._knn[reach] = (jj, ok)
        return self._knn[reach]

    @property
    def size(self) -> int:
        """Lambda."""
        return self.lattice.shape[0]


def _circles_first(
    scene: Scene, j: np.ndarray, ok: np.ndarray, ux: np.ndarray, uy: np.ndarray, inflate: float
) -> tuple[np.ndarray, np.ndarray]:
    """The nearest of each robot's neighbour circles along each of its rays.

    Returns:
        ``(t, arg)`` each ``(n, k)``: distance along the ray (inf if it hits none) and the
        column of ``j`` that it hits.
    """
    c = scene.circles
    return kernels.circles_first(
        np.ascontiguousarray(c[:, 0]),
        np.ascontiguousarray(c[:, 1]),
        np.ascontiguousarray(c[:, 2]),
        np.ascontiguousarray(scene.x, np.float64),
        np.ascontiguousarray(scene.y, np.float64),
        np.ascontiguousarray(j, np.int64),
        np.ascontiguousarray(ok),
        np.ascontiguousarray(ux),
        np.ascontiguousarray(uy),
        float(inflate),
    )


@overload
def clearance(
    scene: Scene,
    angles: np.ndarray,
    depth: float,
    bodies: Literal[True] = ...,
    include: np.ndarray | None = None,
) -> np.ndarray: ...
@overload
def clearance(
    scene: Scene,
    angles: np.ndarray,
    depth: float,
    bodies: Literal[False],
    include: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]: ...
def clearance(
    scene: Scene,
    angles: np.ndarray,
    depth: float,
    bodies: bool = True,
    include: np.ndarray | None = None,
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """How far each robot's disc can travel along each direction before touching (cells).

    Args:
        scene: the bodies and items.
        angles: ``(n, k)`` world directions.
        depth: eta; results are capped there.
        bodies: True: one array, the travel before the disc touches anything. False: the
            pair ``(static, bodies)``, the travel before it touches an item or a wall and
            before it touches another robot or a carried item, kept apart because robots
            move out of the way and items do not.
        include: ``(m,)`` which circles of the scene count as obstacles (default all).

    Returns:
        ``(n, k)`` travel distances in [0, depth] (or two such arrays).
    """
    n, k = angles.shape
    r = scene.radius
    ux, uy = np.cos(angles), np.sin(angles)
    px, py = scene.x[:, None], scene.y[:, None]
    offs = np.array(SWEEP_OFFSETS) * r
    surface = np.sqrt(r * r - offs * offs)  # where the body's edge is along each parallel ray
    ox = (px[None] - offs[:, None, None] * uy[None]).ravel()
    oy = (py[None] + offs[:, None, None] * ux[None]).ravel()
    reps = len(offs)
    t_max = np.repeat(depth + surface, n * k)
    t, _ = march_lattice(
        scene.lattice,
        ox,
        oy,
        np.tile(ux.ravel(), reps),
        np.tile(uy.ravel(), reps),
        t_max,
        scene.half,
    )
    static = (t.reshape(reps, n, k) - surface[:, None, None]).min(axis=0)
    static = np.minimum(static, float(depth))
    static = np.minimum(
        static,
        walls(
            np.broadcast_to(px, (n, k)), np.broadcast_to(py, (n, k)), ux, uy, scene.size, inset=r
        ),
    )
    static = np.clip(static, 0.0, depth)
    others = np.full((n, k), float(depth))
    j, ok = scene.near(depth + 2 * r + scene.radius)
    if include is not None:
        ok = ok & include[j]
    if j.shape[1] and ok.any():
        others = np.clip(_circles_first(scene, j, ok, ux, uy, r)[0], 0.0, depth)
    if not bodies:
        return static, others
    return np.minimum(static, others)


def _first_hits(scene: Scene, angles: np.ndarray, t_max: float, half: float | None = None):
    """Nearest hit along thin rays from robot centres: distance, kind, and what was hit.

    ``half``: half the side of the square each item blocks the ray with (default: the
    item's own, ``scene.half``).

    Returns:
        ``(t, kind, cell, circle)`` each ``(n, k)``: distance (inf if none), Kind value,
        lattice cell index (-1) and circle index (-1).
    """
    n, k = angles.shape
    ux, uy = np.cos(angles), np.sin(angles)
    px = np.repeat(scene.x, k)
    py = np.repeat(scene.y, k)
    t_item, cell = march_lattice(
        scene.lattice, px, py, ux.ravel(), uy.ravel(), t_max, scene.half if half is None else half
    )
    t_item = t_item.reshape(n, k)
    cell = cell.reshape(n, k)
    t_wall = walls(px, py, ux.ravel(), uy.ravel(), scene.size).reshape(n, k)
    t_wall = np.where(t_wall <= t_max, t_wall, np.inf)
    t_circ = np.full((n, k), np.inf)
    circ = np.full((n, k), -1, dtype=np.int64)
    j, ok = scene.near(t_max + scene.radius)
    if j.shape[1]:
        t_circ, nearest = _circles_first(scene, j, ok, ux, uy, 0.0)  # (n, k)
        t_circ = np.where(t_circ <= t_max, t_circ, np.inf)
        circ = np.where(np.isfinite(t_circ), np.take_along_axis(j, nearest, axis=1), -1)
    flat_kinds = scene.lattice.ravel()
    item_kind = np.where(cell >= 0, flat_kinds[np.maximum(cell, 0)], 0)
    t = np.minimum(np.minimum(t_item, t_wall), t_circ)
    kind = np.full((n, k), int(Kind.NOTHING), dtype=np.int64)
    kind = np.where(np.isfinite(t) & (t == t_wall), int(Kind.WALL), kind)
    kind = np.where(np.isfinite(t) & (t == t_circ), int(Kind.ROBOT), kind)
    kind = np.where(np.isfinite(t) & (t == t_item), item_kind, kind)
    cell = np.where((kind == int(Kind.P)) | (kind == int(Kind.NP)), cell, -1)
    circ = np.where(kind == int(Kind.ROBOT), circ, -1)
    return t, kind, cell, circ


def proximity(scene: Scene, bearings: np.ndarray, sensor_range: float):
    """The 8 distance sensors: k_j in [0, 1] and what each sees.

    Rays start at the body surface; k = 1 touching, falling linearly to 0 at the range.

    Returns:
        ``(k, kind)`` each ``(n, len(bearings))``.
    """
    angles = scene.theta[:, None] + bearings[None, :]
    t, kind, _, _ = _first_hits(scene, angles, sensor_range + scene.radius)
    s = t - scene.radius
    k = np.where(np.isfinite(t), np.clip(1.0 - s / sensor_range, 0.0, 1.0), 0.0)
    kind = np.where(np.isfinite(t), kind, int(Kind.NOTHING))
    return k, kind


def camera(
    scene: Scene, n_rays: int, fov: float, camera_range: float, occluder_half: float | None = None
):
    """Unoccluded objects within range of each robot's camera.

    A ray is cast every fov / n_rays; an object is seen if some ray's first hit is on it
    and its centre is within range. ``occluder_half``: half the side of the square an item
    hides what lies behind it with (default its own half side; 0.5 is its whole cell).

    Returns:
        A list per robot of ``(kind, bearing, distance)`` tuples, nearest first.
    """
    n = scene.x.shape[0]
    if fov >= 2 * np.pi - 1e-9:
        rel = np.arange(n_rays) * (2 * np.pi / n_rays)
    else:
        rel = np.linspace(-fov / 2, fov / 2, n_rays)
    angles = scene.theta[:, None] + rel[None, :]
    reach = camera_range + scene.half * np.sqrt(2.0)
    _, kind, cell, circ = _first_hits(scene, angles, reach, occluder_half)
    size = scene.size
    out: list[list[tuple[int, float, float]]] = [[] for _ in range(n)]
    robot_idx = np.repeat(np.arange(n), n_rays)
    for ids, is_item in ((cell.ravel(), True), (circ.ravel(), False)):
        hit = ids >= 0
        if not hit.any():
            continue
        span = int(ids.max()) + 1
        key = np.unique(robot_idx[hit] * span + ids[hit])  # one int per (robot, object)
        rob, obj = key // span, key % span
        if is_item:
            ox, oy = obj // size + 0.5, obj % size + 0.5
            kinds = scene.lattice.ravel()[obj]
        else:
            ox, oy = scene.circles[obj, 0], scene.circles[obj, 1]
            kinds = np.full(obj.size, int(Kind.ROBOT))
        dx, dy = ox - scene.x[rob], oy - scene.y[rob]
        dist = np.hypot(dx, dy)
        bearing = (np.arctan2(dy, dx) - scene.theta[rob] + np.pi) % (2 * np.pi) - np.pi
        ok = dist <= camera_range
        for r, kd, b, d in zip(
            rob[ok].tolist(),
            kinds[ok].tolist(),
            bearing[ok].tolist(),
            dist[ok].tolist(),
            strict=True,
        ):
            out[r].append((kd, b, d))
    for lst in out:
        lst.sort(key=lambda e: e[2])
    return out


#: Offsets of the lattice cells around a robot that the gripper can possibly reach.
_GRIP_WINDOW = np.array([(dx, dy) for dx in range(-2, 3) for dy in range(-2, 3)])


def grippable(scene: Scene, reach: float, half_angle: float):
    """Items the gripper could take: centre within ``radius + reach``, within the cone.

    Returns:
        ``(cells, kinds, dist)`` each ``(n, 25)``: flat cell index (-1 where nothing
        grippable), Kind value (0) and centre distance (inf).
    """
    size = scene.size
    cx = np.floor(scene.x).astype(np.int64)[:, None] + _GRIP_WINDOW[None, :, 0]
    cy = np.floor(scene.y).astype(np.int64)[:, None] + _GRIP_WINDOW[None, :, 1]
    inside = (cx >= 0) & (cx < size) & (cy >= 0) & (cy < size)
    cell = np.where(inside, cx * size + cy, 0)
    kinds = np.where(inside, scene.lattice.ravel()[cell], 0)
    dx = cx + 0.5 - scene.x[:, None]
    dy = cy + 0.5 - scene.y[:, None]
    dist = np.hypot(dx, dy)
    bearing = (np.arctan2(dy, dx) - scene.theta[:, None] + np.pi) % (2 * np.pi) - np.pi
    ok = (kinds > 0) & (dist <= scene.radius + reach) & (np.abs(bearing) <= half_angle)
    return np.where(ok, cell, -1), np.where(ok, kinds, 0), np.where(ok, dist, np.inf)


def front_clearance(
    scene: Scene,
    rows: np.ndarray,
    angles: np.ndarray,
    depth: float,
    front: float,
    half_width: float,
) -> np.ndarray:
    """How far a carried item can travel along each direction before it touches (cells).

    A loaded robot that drives along a direction ahead of it pushes its carried item first,
    so its clearance is the smaller of its disc's (:func:`clearance`) and the item's. The
    item is taken as lying across the direction of travel, its front ``front`` from the
    robot's centre and ``half_width`` to each side (it sits inside the disc's corridor, so
    the disc's rays see everything beside it).

    Args:
        scene: the bodies and items.
        rows: ``(m,)`` the loaded robots.
        angles: ``(m, k)`` world directions for those robots.
        depth: eta; results are capped there.
        front: distance from the robot's centre to the item's front face (cells).
        half_width: half the carried item's width (cells).

    Returns:
        ``(m, k)`` travel distances in [0, depth].
    """
    m, k = angles.shape
    if m == 0:
        return np.zeros((0, k))
    ux, uy = np.cos(angles), np.sin(angles)
    px, py = scene.x[rows][:, None], scene.y[rows][:, None]
    offs = np.array([0.0, -0.9 * half_width, 0.9 * half_width])
    ox = (px[None] - offs[:, None, None] * uy[None]).ravel()
    oy = (py[None] + offs[:, None, None] * ux[None]).ravel()
    reps = len(offs)
    t, _ = march_lattice(
        scene.lattice,
        ox,
        oy,
        np.tile(ux.ravel(), reps),
        np.tile(uy.ravel(), reps),
        depth + front,
        scene.half,
    )
    best = t.reshape(reps, m, k).min(axis=0) - front
    # The item's leading edge as a disc of radius half_width, centred that far behind it.
    lead = front - half_width
    best = np.minimum(
        best,
        walls(
            np.broadcast_to(px, (m, k)),
            np.broadcast_to(py, (m, k)),
            ux,
            uy,
            scene.size,
            inset=half_width,
        )
        - lead,
    )
    j, ok = scene.near(depth + 2 * scene.radius + front)
    if j.shape[1]:
        sub = Scene(
            scene.lattice,
            scene.half,
            scene.x[rows],
            scene.y[rows],
            scene.theta[rows],
            scene.radius,
            scene.circles,
            scene.owner,
        )
        tc, _ = _circles_first(sub, j[rows], ok[rows], ux, uy, half_width)
        best = np.minimum(best, tc - lead)
    return np.clip(best, 0.0, depth)


def rotation_clear(scene: Scene, rows: np.ndarray, radius: float) -> np.ndarray:
    """Whether each robot of ``rows`` can turn on the spot: nothing within ``radius``.

    ``radius`` is the farthest point of the robot and its load from its centre (for a
    loaded e-puck the outer corners of the carried item). Items and walls count; other
    robots do not: a turning robot only nudges a neighbour, which gives way.

    Returns:
        ``(m,)`` bool.
    """
    m = rows.size
    if m == 0:
        return np.zeros(0, dtype=bool)
    x, y = scene.x[rows], scene.y[rows]
    size = scene.size
    clear = (x >= radius) & (y >= radius) & (x <= size - radius) & (y <= size - radius)
    w = int(np.ceil(radius + scene.half))
    offs = np.arange(-w, w + 1)
    cx = np.floor(x).astype(np.int64)[:, None, None] + offs[None, :, None]
    cy = np.floor(y).astype(np.int64)[:, None, None] + offs[None, None, :]
    inside = (cx >= 0) & (cx < size) & (cy >= 0) & (cy < size)
    kinds = np.where(inside, scene.lattice[np.clip(cx, 0, size - 1), np.clip(cy, 0, size - 1)], 0)
    gx = np.maximum(np.abs(cx + 0.5 - x[:, None, None]) - scene.half, 0.0)
    gy = np.maximum(np.abs(cy + 0.5 - y[:, None, None]) - scene.half, 0.0)
    clear &= ~((kinds > 0) & (np.hypot(gx, gy) < radius)).any(axis=(1, 2))
    return clear
