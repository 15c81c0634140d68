"""Continuous sensing for all robots at once: distance sensors, camera, gripper, beacons.

The sensors are one compiled loop over the robots (numba) on a :class:`~.scene.Scene`:
each robot's distance-sensor rays are marched through the lattice and tested against the
walls and its nearest bodies (``rays.py``), its camera's first hits come from a nearest-first
sweep (``camera.py``), and its gripper and sink beacons are measured in the same pass. All
lengths are in cells. The continuous backend calls :func:`sense` once a step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .camera import _offsets, camera_bearings, camera_hits
from .kernels import INF, circle_one, inverse, march_inv, wall_inv
from .rays import (
    _NOTHING,
    _NP,
    _P,
    _ROBOT,
    Rays,
    circles_along,
    grip_cell,
    nearest,
    rotate,
    wrap,
)
from .scene import Scene

__all__ = [
    "Rays",
    "Readings",
    "Scene",
    "camera_bearings",
    "index_reach",
    "sense",
]


@njit(cache=True, nogil=True)
def _sense(
    flat,
    size,
    half,
    occ_half,
    x,
    y,
    th,
    radius,
    cx,
    cy,
    cr,
    nj,
    nd2,
    nc,
    prox_c,
    prox_s,
    prox_step,
    prox_full,
    prox_range,
    cam_c,
    cam_s,
    cam_step,
    cam_full,
    cam_range,
    off_x,
    off_y,
    off_lb,
    grip_reach,
    grip_half_angle,
    sinks,
    sink_reach,
    prox_k,
    prox_kind,
    cam_kind,
    cam_bear,
    cam_dist,
    cam_n,
    grip,
    beacon,
):  # pragma: no cover
    n = x.shape[0]
    prox_t = prox_range + radius
    prox_reach2 = (prox_t + radius) ** 2
    cam_t = cam_range + half * math.sqrt(2.0)
    cam_reach2 = (cam_t + radius) ** 2
    n_prox = prox_c.shape[0]
    n_rays = cam_c.shape[0]
    none = np.ones(0, dtype=np.bool_)
    pux = np.empty(n_prox)
    puy = np.empty(n_prox)
    pt = np.empty(n_prox)
    pc = np.empty(n_prox, dtype=np.int64)
    ux = np.empty(n_rays)
    uy = np.empty(n_rays)
    keys = np.empty(n_rays, dtype=np.int64)
    hits = np.empty(n_rays, dtype=np.int64)
    dist = np.empty(n_rays)
    bear = np.empty(n_rays)
    kinds = np.empty(n_rays, dtype=np.int64)
    n_cells = size * size
    p_base = math.atan2(prox_s[0], prox_c[0]) if n_prox else 0.0
    c_base = math.atan2(cam_s[0], cam_c[0]) if n_rays else 0.0
    for i in range(n):
        xi, yi, ti = x[i], y[i], th[i]
        row_j, row_d, row_c = nj[i], nd2[i], nc[i]
        # the distance sensors, from the body's surface
        rotate(ti, prox_c, prox_s, pux, puy)
        circles_along(
            xi,
            yi,
            ti + p_base,
            prox_step,
            prox_full,
            pux,
            puy,
            cx,
            cy,
            cr,
            row_j,
            row_d,
            row_c,
            prox_reach2,
            0.0,
            none,
            False,
            pt,
            pc,
        )
        for s in range(n_prox):
            u, v = pux[s], puy[s]
            iu, iv = inverse(u), inverse(v)
            t_item, cell = march_inv(flat, size, xi, yi, u, v, iu, iv, prox_t, half)
            t_wall = wall_inv(xi, yi, u, v, iu, iv, size, 0.0)
            t, kind, _, _ = nearest(flat, t_item, cell, t_wall, pt[s], pc[s], prox_t)
            if t == INF:
                prox_k[i, s] = 0.0
                prox_kind[i, s] = _NOTHING
            else:
                prox_k[i, s] = min(max(1.0 - (t - radius) / prox_range, 0.0), 1.0)
                prox_kind[i, s] = kind
        # the camera: every object some ray meets first, once
        rotate(ti, cam_c, cam_s, ux, uy)
        camera_hits(
            flat,
            size,
            occ_half,
            xi,
            yi,
            ti + c_base,
            cam_step,
            cam_full,
            ux,
            uy,
            cx,
            cy,
            cr,
            row_j,
            row_d,
            row_c,
            cam_reach2,
            cam_t,
            off_x,
            off_y,
            off_lb,
            hits,
        )
        nk = 0
        last = -1
        for s in range(n_rays):
            key = hits[s]
            if key < 0 or key == last:  # neighbouring rays mostly meet the same object
                continue
            if key >= n_cells:  # a body, unless the wall comes first (a body wins that tie)
                u, v = ux[s], uy[s]
                jc = key - n_cells
                t = circle_one(cx[jc] - xi, cy[jc] - yi, cr[jc], u, v)
                if t > wall_inv(xi, yi, u, v, inverse(u), inverse(v), size, 0.0):
                    continue
            last = key
            seen = False
            for q in range(nk):
                if keys[q] == key:
                    seen = True
                    break
            if not seen:
                keys[nk] = key
                nk += 1
        keys[:nk].sort()  # items by cell, then bodies by circle, as ties are resolved
        m = 0
        for q in range(nk):
            key = keys[q]
            if key < n_cells:
                ox = key // size + 0.5
                oy = key % size + 0.5
                kind = int(flat[key])
            else:
                ox = cx[key - n_cells]
                oy = cy[key - n_cells]
                kind = _ROBOT
            dx = ox - xi
            dy = oy - yi
            d = math.hypot(dx, dy)
            if d > cam_range:
                continue
            # stable insertion by distance: nearest first, ties in key order
            p = m
            while p > 0 and dist[p - 1] > d:
                dist[p] = dist[p - 1]
                bear[p] = bear[p - 1]
                kinds[p] = kinds[p - 1]
                p -= 1
            dist[p] = d
            bear[p] = wrap(math.atan2(dy, dx) - ti)
            kinds[p] = kind
            m += 1
        cam_n[i] = m
        for q in range(m):
            cam_kind[i, q] = kinds[q]
            cam_bear[i, q] = bear[q]
            cam_dist[i, q] = dist[q]
        # the gripper: which kinds it could take now
        reach = radius + grip_reach
        grip[i, 0] = grip_cell(flat, size, xi, yi, ti, _P, reach, grip_half_angle) >= 0
        grip[i, 1] = grip_cell(flat, size, xi, yi, ti, _NP, reach, grip_half_angle) >= 0
        # the sink beacons: bearing and distance to the centre, and whether in reach
        for s in range(sinks.shape[0]):
            x0, y0, x1, y1 = sinks[s, 0], sinks[s, 1], sinks[s, 2], sinks[s, 3]
            dx = (x0 + x1) / 2.0 - xi
            dy = (y0 + y1) / 2.0 - yi
            beacon[i, s, 0] = wrap(math.atan2(dy, dx) - ti)
            beacon[i, s, 1] = math.hypot(dx, dy)
            gx = max(max(x0 - xi, 0.0), xi - x1)
            gy = max(max(y0 - yi, 0.0), yi - y1)
            beacon[i, s, 2] = 1.0 if math.hypot(gx, gy) <= sink_reach else 0.0


@dataclass
class Readings:
    """Every robot's raw sensor readings of one instant, as arrays.

    The backend builds the Perceptions from them.

    Attributes:
        proximity: ``(n, 8)`` k_j in [0, 1].
        proximity_kinds: ``(n, 8)`` Kind values of what each distance sensor sees.
        camera_kind: ``(n, d)`` Kind values of the camera's detections, nearest first,
        camera_bearing: their bearings (rad),
        camera_distance: and distances (cells),
        camera_count: ``(n,)`` and how many of each row are real.
        grip: ``(n, 2)`` whether the gripper could take a P item, an NP item.
        beacons: ``(n, sinks, 3)`` bearing, distance and at-sink (0 or 1) per sink.
    """

    proximity: np.ndarray
    proximity_kinds: np.ndarray
    camera_kind: np.ndarray
    camera_bearing: np.ndarray
    camera_distance: np.ndarray
    camera_count: np.ndarray
    grip: np.ndarray
    beacons: np.ndarray


def index_reach(
    sensor_range: float,
    camera_range: float,
    depth: float,
    radius: float,
    half: float,
    carry_front: float,
) -> float:
    """The farthest any query of a step looks for bodies (centre to centre, cells).

    Distance sensors reach range + 2 radii, the camera its range + an item's half
    diagonal + a radius, the disc's clearance depth + 3 radii and a carried item's
    depth + 2 radii + its front: one index at the largest serves them all.
    """
    return max(
        sensor_range + 2 * radius,
        camera_range + half * math.sqrt(2.0) + radius,
        depth + 3 * radius,
        depth + 2 * radius + carry_front,
    )


def sense(
    scene: Scene,
    proximity: Rays,
    sensor_range: float,
    camera: Rays,
    camera_range: float,
    occluder_half: float,
    grip_reach: float,
    grip_half_angle: float,
    sinks: np.ndarray,
    sink_reach: float,
) -> Readings:
    """Every sensor of every robot in one compiled pass.

    Args:
        scene: what the sensors look at.
        proximity: the distance sensors' rays (relative to the heading).
        sensor_range: distance-sensor range from the body's surface (cells).
        camera: the camera's rays (:func:`camera_bearings`).
        camera_range: centre to centre (cells).
        occluder_half: half the side of the square an item hides what lies behind it with.
        grip_reach: how far the gripper reaches beyond the body's surface (cells).
        grip_half_angle: the gripper cone's half width (rad).
        sinks: ``(s, 4)`` each sink's x0, y0, x1, y1 (cells).
        sink_reach: distance from a sink's rectangle within which a robot is at it.
    """
    n = scene.x.shape[0]
    k = proximity.cos.shape[0]
    d = camera.cos.shape[0]
    j, d2, count = scene.index(
        max(
            sensor_range + 2 * scene.radius,
            camera_range + scene.half * math.sqrt(2.0) + scene.radius,
        )
    )
    r = Readings(
        np.zeros((n, k)),
        np.zeros((n, k), dtype=np.int64),
        np.zeros((n, d), dtype=np.int64),
        np.zeros((n, d)),
        np.zeros((n, d)),
        np.zeros(n, dtype=np.int64),
        np.zeros((n, 2), dtype=np.bool_),
        np.zeros((n, sinks.shape[0], 3)),
    )
    _sense(
        scene.flat,
        scene.size,
        scene.half,
        float(occluder_half),
        scene.x,
        scene.y,
        scene.theta,
        scene.radius,
        scene.cx,
        scene.cy,
        scene.cr,
        j,
        d2,
        count,
        proximity.cos,
        proximity.sin,
        proximity.step,
        proximity.full,
        float(sensor_range),
        camera.cos,
        camera.sin,
        camera.step,
        camera.full,
        float(camera_range),
        *_offsets(camera_range + scene.half * math.sqrt(2.0), float(occluder_half)),
        float(grip_reach),
        float(grip_half_angle),
        np.ascontiguousarray(sinks, np.float64),
        float(sink_reach),
        r.proximity,
        r.proximity_kinds,
        r.camera_kind,
        r.camera_bearing,
        r.camera_distance,
        r.camera_count,
        r.grip,
        r.beacons,
    )
    return r
