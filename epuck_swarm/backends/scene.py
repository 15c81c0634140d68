"""What the continuous sensors look at in one instant: lattice, poses, bodies, neighbours.

A :class:`Scene` holds the item lattice, the robots' true poses and the circles of every
body a ray can hit (robot discs, then carried items), with one neighbour index
(:func:`.kernels.neighbours`) that every query of the instant shares. All lengths are in
cells.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import kernels

#: How many of its nearest bodies a robot's rays are tested against: nearer bodies occlude
#: farther ones, so the nearest few decide every ray in a crowd, and a fixed count keeps
#: the cost per robot flat however dense the swarm.
NEIGHBOURS = 16


class Scene:
    """What the sensors look at this instant (cells, radians).

    Args:
        lattice: ``(size, size)`` item kinds.
        half: half the side of an item square.
        x: ``(n,)`` the robots' true x,
        y: y,
        theta: and heading.
        radius: robot radius.
        circles: ``(m, 3)`` x, y, radius of every body a ray can hit other than items and
            walls: the robots first (row i = robot i), then carried items.
        owner: ``(m,)`` the robot each circle belongs to.

    Attributes:
        reach: how far (centre to centre) the neighbour index looks; a query beyond it
            rebuilds the index.
    """

    def __init__(
        self,
        lattice: np.ndarray,
        half: float,
        x: np.ndarray,
        y: np.ndarray,
        theta: np.ndarray,
        radius: float,
        circles: np.ndarray,
        owner: np.ndarray,
    ):
        c = np.ascontiguousarray(circles, dtype=np.float64).reshape(-1, 3)
        f64 = np.float64
        cx, cy, cr = (np.ascontiguousarray(c[:, k]) for k in range(3))
        self._set(
            lattice,
            half,
            radius,
            np.ascontiguousarray(x, f64),
            np.ascontiguousarray(y, f64),
            np.ascontiguousarray(theta, f64),
            cx,
            cy,
            cr,
            np.ascontiguousarray(owner, dtype=np.int64),
        )

    def _set(self, lattice, half, radius, x, y, theta, cx, cy, cr, owner) -> None:
        self.lattice, self.half, self.radius = lattice, half, radius
        self.flat = np.ascontiguousarray(lattice).ravel()
        self.x, self.y, self.theta = x, y, theta
        self.cx, self.cy, self.cr, self.owner = cx, cy, cr, owner
        self.neighbours = NEIGHBOURS
        self.reach = 0.0
        self._index: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    @classmethod
    def of_swarm(
        cls,
        lattice: np.ndarray,
        half: float,
        pose: np.ndarray,
        radius: float,
        carried: np.ndarray,
        carry: float,
        reach: float,
    ) -> Scene:
        """The scene of a swarm: robot discs, then each carried item ``carry`` cells ahead.

        Built in one compiled pass, with its neighbour index for ``reach``.
        """
        scene = cls.__new__(cls)
        scene._set(lattice, half, radius, *_swarm_circles(pose, carried, radius, half, carry))
        scene.index(reach)
        return scene

    @property
    def circles(self) -> np.ndarray:
        """``(m, 3)`` x, y and radius of every body's circle."""
        return np.column_stack([self.cx, self.cy, self.cr])

    @property
    def size(self) -> int:
        """Lambda."""
        return int(self.lattice.shape[0])

    def index(self, reach: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The shared neighbour index, built once for at least ``reach``.

        Returns:
            ``(j, d2, count)`` of :func:`.kernels.neighbours`.
        """
        if self._index is None or reach > self.reach:
            self.reach = max(reach, self.reach)
            n = self.x.shape[0]
            # The index is over circle centres; the robots' own are rows 0..n-1 of it.
            self._index = kernels.neighbours(
                self.cx, self.cy, self.owner, n, self.neighbours, self.reach, float(self.size)
            )
        return self._index

    def near(self, reach: float) -> tuple[np.ndarray, np.ndarray]:
        """The ``neighbours`` nearest bodies of each robot within ``reach``, not its own.

        Returns:
            ``(j, ok)`` each ``(n, neighbours)``: circle indices and which are real.
        """
        j, d2, _ = self.index(reach)
        return j, d2 < reach * reach


@njit(cache=True, nogil=True)
def _swarm_circles(pose, carried, radius, half, carry):  # pragma: no cover
    """The robots' poses and the circles of their discs and carried items, as arrays."""
    n = pose.shape[0]
    m = n
    for i in range(n):
        if carried[i] != 0:
            m += 1
    x, y, th = np.empty(n), np.empty(n), np.empty(n)
    cx, cy, cr = np.empty(m), np.empty(m), np.empty(m)
    owner = np.empty(m, dtype=np.int64)
    k = n
    for i in range(n):
        x[i], y[i], th[i] = pose[i, 0], pose[i, 1], pose[i, 2]
        cx[i], cy[i], cr[i], owner[i] = x[i], y[i], radius, i
        if carried[i] != 0:
            cx[k] = x[i] + carry * math.cos(th[i])
            cy[k] = y[i] + carry * math.sin(th[i])
            cr[k], owner[k] = half, i
            k += 1
    return x, y, th, cx, cy, cr, owner


#: The one angle wrap (``angles.wrap``), compiled for the kernels.
