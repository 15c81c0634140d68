"""Continuous sensing for all robots at once: clearance fan, distance sensors, camera, gripper.

Pure numpy over the robots' true poses, the item lattice and the circles of robots and
carried items; all lengths in cells. The continuous backend calls it; tests check it against
analytic geometry.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from ..contract import Kind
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


def _circle_t(
    scene: Scene, j: np.ndarray, ok: np.ndarray, ux: np.ndarray, uy: np.ndarray, inflate: float
) -> np.ndarray:
    """``(n, m, k)`` distance along each robot's rays to each of its neighbour circles."""
    c = scene.circles[j]  # (n, m, 3)
    fx = (c[:, :, 0] - scene.x[:, None])[:, :, None]
    fy = (c[:, :, 1] - scene.y[:, None])[:, :, None]
    along = fx * ux[:, None, :] + fy * uy[:, None, :]
    r2 = ((c[:, :, 2] + inflate) ** 2)[:, :, None]
    perp2 = fx * fx + fy * fy - along * along
    t = along - np.sqrt(np.maximum(r2 - perp2, 0.0))
    hit = (perp2 <= r2) & (along > 0) & ok[:, :, None]
    return np.where(hit, np.maximum(t, 0.0), np.inf)


def clearance(scene: Scene, angles: np.ndarray, depth: float) -> np.ndarray:
    """How far each robot's disc can travel along each direction before touching (cells).

    Args:
        scene: the bodies and items.
        angles: ``(n, k)`` world directions.
        depth: eta; results are capped there.

    Returns:
        ``(n, k)`` travel distances in [0, depth].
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
    best = (t.reshape(reps, n, k) - surface[:, None, None]).min(axis=0)
    best = np.minimum(best, float(depth))
    best = np.minimum(
        best,
        walls(
            np.broadcast_to(px, (n, k)), np.broadcast_to(py, (n, k)), ux, uy, scene.size, inset=r
        ),
    )
    j, ok = scene.near(depth + 2 * r + scene.radius)
    if j.shape[1]:
        best = np.minimum(best, _circle_t(scene, j, ok, ux, uy, r).min(axis=1))
    return np.clip(best, 0.0, depth)


def _first_hits(scene: Scene, angles: np.ndarray, t_max: float):
    """Nearest hit along thin rays from robot centres: distance, kind, and what was hit.

    Returns:
        ``(t, kind, cell, circle)`` each ``(n, k)``: distance (inf if none), Kind value,
        lattice cell index (-1) and circle index (-1).
    """
    n, k = angles.shape
    ux, uy = np.cos(angles), np.sin(angles)
    px = np.repeat(scene.x, k)
    py = np.repeat(scene.y, k)
    t_item, cell = march_lattice(scene.lattice, px, py, ux.ravel(), uy.ravel(), t_max, scene.half)
    t_item = t_item.reshape(n, k)
    cell = cell.reshape(n, k)
    t_wall = walls(px, py, ux.ravel(), uy.ravel(), scene.size).reshape(n, k)
    t_wall = np.where(t_wall <= t_max, t_wall, np.inf)
    t_circ = np.full((n, k), np.inf)
    circ = np.full((n, k), -1, dtype=np.int64)
    j, ok = scene.near(t_max + scene.radius)
    if j.shape[1]:
        tc = _circle_t(scene, j, ok, ux, uy, 0.0)  # (n, m, k)
        nearest = np.argmin(tc, axis=1)  # (n, k)
        t_circ = np.take_along_axis(tc, nearest[:, None, :], axis=1)[:, 0, :]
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


def camera(scene: Scene, n_rays: int, fov: float, camera_range: float):
    """Unoccluded objects within range of each robot's camera.

    A ray is cast every fov / n_rays; an object is seen if some ray's first hit is on it
    and its centre is within range.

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
    _, kind, cell, circ = _first_hits(scene, angles, reach)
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
