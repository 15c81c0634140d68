"""The controllers' shared moves, compiled: one robot's row of the swarm's arrays at a time.

The compiled twins of :mod:`.moves`, :class:`~epuck_swarm.navigation.RandomWalk` and the
Action builders of :mod:`epuck_swarm.contract`, for the swarm programs
(``epuck_swarm.swarm``). Each takes the swarm's arrays and a robot index and computes what
its Python twin computes from that robot's Perception, with the same floating-point
operations in the same order (``epuck_swarm.compiled``), so the two paths give one trace.

A command row starts as STOP (heading NaN, speed 1, avoid on, no grip, no release, no
target); the setters below write the fields an Action builder would set.
"""

from __future__ import annotations

import math

from numba import njit

from epuck_swarm.compiled import hypot, wrap

_TAU = 2.0 * math.pi
NOTHING, P, NP, ROBOT, WALL = 0, 1, 2, 3, 4


@njit(cache=True, nogil=True)
def draw(buf, pos, i):  # pragma: no cover
    """Robot i's next uniform draw (``RobotDraws``: topped up before the decision)."""
    v = buf[i, pos[i]]
    pos[i] += 1
    return v


@njit(cache=True, nogil=True)
def nearest(cam_kind, cam_count, i, kind):  # pragma: no cover
    """Index of robot i's nearest camera detection of ``kind``, or -1 (``Perception.nearest``)."""
    for q in range(cam_count[i]):
        if cam_kind[i, q] == kind:
            return q
    return -1


@njit(cache=True, nogil=True)
def steer(c_heading, c_avoid, c_target, i, bearing):  # pragma: no cover
    """``contract.steer``: cruise towards ``bearing``, avoiding obstacles."""
    c_heading[i] = bearing
    c_avoid[i] = True
    c_target[i] = math.inf


@njit(cache=True, nogil=True)
def drive_at(c_heading, c_avoid, c_target, i, bearing, distance):  # pragma: no cover
    """``contract.drive_at``: cruise at an object ``distance`` away, avoidance off."""
    c_heading[i] = bearing
    c_avoid[i] = False
    c_target[i] = distance


@njit(cache=True, nogil=True)
def walk_bearing(
    i,
    direction,
    remaining,
    max_length,
    clarity,
    window,
    heading,
    prox,
    prox_kind,
    bearings,
    buf,
    pos,
):  # pragma: no cover
    """``RandomWalk.bearing``: this step's bearing of robot i's walk (a new leg if due)."""
    new_leg = remaining[i] <= 0
    if not new_leg:
        h = heading[i]
        ahead = wrap(direction[i] - h)
        for s in range(prox_kind.shape[1]):
            if (
                prox_kind[i, s] == WALL
                and prox[i, s] >= clarity
                and abs(wrap(bearings[s] - ahead)) < window
            ):
                new_leg = True
                break
    if new_leg:
        direction[i] = _TAU * draw(buf, pos, i)
        remaining[i] = max_length * draw(buf, pos, i)
    remaining[i] -= 1.0
    return wrap(direction[i] - heading[i])


@njit(cache=True, nogil=True)
def distance_to(sx, sy, position, i):  # pragma: no cover
    """``moves.distance_to``: the length of the PI vector from robot i to (sx, sy)."""
    return hypot(sx - position[i, 0], sy - position[i, 1])


@njit(cache=True, nogil=True)
def bearing_to(sx, sy, position, heading, i):  # pragma: no cover
    """``moves.towards``' bearing: the body-frame bearing of the PI vector to (sx, sy)."""
    vx = sx - position[i, 0]
    vy = sy - position[i, 1]
    return wrap(math.atan2(vy, vx) - heading[i])


@njit(cache=True, nogil=True)
def compass(bearing, distance, heading):  # pragma: no cover
    """``navigation.to_compass``: a body-frame reading as a compass-frame vector."""
    a = heading + bearing
    return distance * math.cos(a), distance * math.sin(a)
