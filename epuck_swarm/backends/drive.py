"""The e-puck's wheels: from a direction of travel to wheel speeds, forwards or backwards.

Pure numpy over all robots, in SI units; the continuous backend calls it every tick. A
differential-drive robot turns on the spot by running its wheels in opposite directions and
backs up by running both backwards; both are limited by the same wheel speed.
"""

from __future__ import annotations

import math

import numpy as np

TAU = 2.0 * math.pi


def wrap(a: np.ndarray) -> np.ndarray:
    """Angles folded into [-pi, pi)."""
    return (a + math.pi) % TAU - math.pi


def wheel_command(
    err: np.ndarray,
    speed: np.ndarray,
    reverse: np.ndarray,
    half_axle: float,
    max_wheel_speed: float,
    turn_gain: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Forward speed v (m/s, negative backwards) and turn rate w (rad/s) of each robot.

    Args:
        err: heading error (rad) of the side that leads: the front when driving forwards,
            the back when ``reverse``.
        speed: the wanted speed along the direction of travel (m/s, >= 0).
        reverse: which robots drive backwards.
        half_axle: half the wheel separation (m).
        max_wheel_speed: wheel rim speed limit (m/s).
        turn_gain: turn rate per radian of error (1/s).

    The robot turns at ``turn_gain * err`` (within what the wheels allow) and drives at
    ``speed * cos(err)``, none while the error exceeds 90 degrees: a large error is turned
    away on the spot first. Both wheels are scaled together when one would exceed its limit,
    so the curvature is kept.
    """
    w_max = max_wheel_speed / half_axle
    w = np.clip(turn_gain * err, -w_max, w_max)
    v = speed * np.maximum(np.cos(err), 0.0)
    v = np.where(reverse, -v, v)
    peak = np.maximum(np.abs(v - w * half_axle), np.abs(v + w * half_axle))
    scale = np.where(peak > max_wheel_speed, max_wheel_speed / np.maximum(peak, 1e-12), 1.0)
    return v * scale, w * scale
