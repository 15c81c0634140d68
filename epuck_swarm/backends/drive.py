"""The e-puck's wheels every tick: heading controller, brake, wheel limits and odometry.

Two compiled passes over the swarm frame each tick's physics. Before it, :func:`command`
turns every robot's planned direction into wheel speeds (forwards or backwards, within the
wheel limit, braking for the room ahead) and writes them into the velocity rows that one
``pymunk.batch`` write hands to the bodies. After it, :func:`observe` reads the one
``pymunk.batch`` read of the bodies into poses, integrates each robot's wheel odometry into
its path-integration vector, and keeps the bodies' velocities for the next write. Lengths
are in cells where the controllers see them and in metres where the bodies move.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .rays import wrap


@njit(cache=True, nogil=True)
def wheel_command(err, speed, reverse, half_axle, max_wheel_speed, turn_gain):  # pragma: no cover
    """Forward speed v (m/s, negative backwards) and turn rate w (rad/s) of one robot.

    Args:
        err: heading error (rad) of the side that leads: the front when driving forwards,
            the back when ``reverse``.
        speed: the wanted speed along the direction of travel (m/s, >= 0).
        reverse: whether the robot drives backwards.
        half_axle: half the wheel separation (m).
        max_wheel_speed: wheel rim speed limit (m/s).
        turn_gain: turn rate per radian of error (1/s).

    The robot turns at ``turn_gain * err`` (within what the wheels allow) and drives at
    ``speed * cos(err)``, none while the error exceeds 90 degrees: a large error is turned
    away on the spot first. Both wheels are scaled together when one would exceed its limit,
    so the curvature is kept.
    """
    w_max = max_wheel_speed / half_axle
    w = min(max(turn_gain * err, -w_max), w_max)
    v = speed * max(math.cos(err), 0.0)
    if reverse:
        v = -v
    peak = max(abs(v - w * half_axle), abs(v + w * half_axle))
    if peak > max_wheel_speed:
        scale = max_wheel_speed / max(peak, 1e-12)
        return v * scale, w * scale
    return v, w


def wheel_motion(
    left: np.ndarray, right: np.ndarray, wheel_radius: float, half_axle: float, max_rim: float
) -> np.ndarray:
    """``(n, 2)`` forward speed (m/s) and turn rate (rad/s) for wheel speeds in rad/s.

    Each wheel is clipped at the rim speed ``max_rim`` (m/s), the e-puck's motor limit;
    then v = (v_l + v_r) / 2 and w = (v_r - v_l) / axle, the differential drive.
    """
    limit = max_rim / wheel_radius
    v_l = np.clip(left, -limit, limit) * wheel_radius
    v_r = np.clip(right, -limit, limit) * wheel_radius
    return np.column_stack([(v_l + v_r) / 2.0, (v_r - v_l) / (2.0 * half_axle)])


@njit(cache=True, nogil=True)
def command(
    pose,
    direction,
    free,
    reverse,
    moving,
    speed,
    wheeled,
    wheel,
    geared,
    robot_rows,
    control_rows,
    cell,
    cruise_speed,
    brake_horizon,
    half_axle,
    max_wheel_speed,
    turn_gain,
    tick_seconds,
    vel,
):  # pragma: no cover
    """Write every robot's commanded velocity into the bodies' velocity rows ``vel``.

    Args:
        pose: ``(n, 3)`` x, y (cells) and heading (rad).
        direction: ``(n,)`` the planned world direction of travel (rad).
        free: ``(n,)`` room along it (cells): the robot slows so that it would cover it in
            no less than ``brake_horizon`` seconds, as an e-puck's proximity-driven speed
            control does.
        reverse: ``(n,)`` which robots back along ``direction``.
        moving: ``(n,)`` which robots drive at all.
        speed: ``(n,)`` the wanted fraction of cruise speed.
        wheeled: ``(n,)`` which robots' controllers set their wheel speeds themselves
            (``Action.wheels``): they drive at ``wheel``, with no heading controller and
            no brake.
        wheel: ``(n, 2)`` those robots' forward speed v (m/s) and turn rate w (rad/s).
        geared: ``(n,)`` which robots turn through a gear joint (the loaded ones, whose item
            feels torques from its contacts); the others' discs are turned directly.
        robot_rows: ``(n,)`` the robots' rows in ``vel``,
        control_rows: and their wheels' (control bodies').
        cell: metres per cell.
        cruise_speed: (m/s).
        brake_horizon: (s).
        half_axle: (m).
        max_wheel_speed: (m/s).
        turn_gain: (1/s).
        tick_seconds: one tick (s).
        vel: ``(bodies, 3)`` vx, vy (m/s) and w (rad/s) of every body, in batch order.

    The wheels drive along the chord of the arc they would drive in a tick (the heading half
    a tick ahead): exact for constant curvature, and one write per tick.
    """
    for i in range(pose.shape[0]):
        th = pose[i, 2]
        v = 0.0
        w = 0.0
        if wheeled[i]:
            v = wheel[i, 0]
            w = wheel[i, 1]
        elif moving[i]:
            s = min(cruise_speed * speed[i], free[i] * cell / brake_horizon)
            err = wrap(direction[i] - th - (math.pi if reverse[i] else 0.0))
            v, w = wheel_command(err, s, reverse[i], half_axle, max_wheel_speed, turn_gain)
        chord = th + w * tick_seconds / 2.0
        c = control_rows[i]
        vel[c, 0] = v * math.cos(chord)
        vel[c, 1] = v * math.sin(chord)
        vel[c, 2] = w
        if not geared[i]:
            vel[robot_rows[i], 2] = w


@njit(cache=True, nogil=True)
def observe(
    vals, robot_rows, cell, half_axle, noise, pose, prev, pi, travelled, vel, rolled
):  # pragma: no cover
    """Poses from one batch read, wheel odometry into PI, and the velocities kept.

    Args:
        vals: ``(bodies, 6)`` angle, x, y (m), vx, vy (m/s), w (rad/s) of every body.
        robot_rows: ``(n,)`` the robots' rows in ``vals``.
        cell: metres per cell.
        half_axle: (m).
        noise: ``(2, n)`` relative error of each wheel's measured displacement this tick
            (left, right), or ``(0, n)`` for exact odometry.
        pose: ``(n, 3)`` written: x, y (cells), heading (rad).
        prev: ``(n, 3)`` the poses of the tick before (updated to ``pose``).
        pi: ``(n, 3)`` each robot's path-integration x, y (cells) and heading (rad).
        travelled: ``(n,)`` distance driven (cells).
        vel: ``(bodies, 3)`` written: every body's velocity, for the next command.
        rolled: ``(n, 2)`` each wheel's measured rolling (m, left and right), summed: the
            wheel encoders (``Perception.senses``).

    The wheels measure rolling, not sliding: a robot pushed sideways integrates only the
    forward part of its motion.
    """
    for b in range(vals.shape[0]):
        vel[b, 0] = vals[b, 3]
        vel[b, 1] = vals[b, 4]
        vel[b, 2] = vals[b, 5]
    noisy = noise.shape[0] == 2
    for i in range(robot_rows.shape[0]):
        r = robot_rows[i]
        x = vals[r, 1] / cell
        y = vals[r, 2] / cell
        th = vals[r, 0]
        pose[i, 0] = x
        pose[i, 1] = y
        pose[i, 2] = th
        dth = wrap(th - prev[i, 2])
        mid = prev[i, 2] + dth / 2.0
        dx = (x - prev[i, 0]) * cell
        dy = (y - prev[i, 1]) * cell
        forward = dx * math.cos(mid) + dy * math.sin(mid)  # metres along the body axis
        left = forward - dth * half_axle
        right = forward + dth * half_axle
        if noisy:
            left = left * (1.0 + noise[0, i])
            right = right * (1.0 + noise[1, i])
        rolled[i, 0] += left
        rolled[i, 1] += right
        fwd = (left + right) / 2.0 / cell
        turn = (right - left) / (2.0 * half_axle)
        h = pi[i, 2] + turn / 2.0
        pi[i, 0] += fwd * math.cos(h)
        pi[i, 1] += fwd * math.sin(h)
        pi[i, 2] = wrap(pi[i, 2] + turn)
        travelled[i] += math.hypot(dx, dy) / cell
        prev[i, 0] = x
        prev[i, 1] = y
        prev[i, 2] = th
