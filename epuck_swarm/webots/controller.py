"""The ``controller`` module a Webots script imports, emulated: Robot and the devices.

Inside a Webots run, ``from controller import Robot`` (or ``import controller``) gives this
module; outside one, the name is whatever it was before (``runtime.py`` arranges it).
"""

from __future__ import annotations

from .devices import (
    LED,
    Accelerometer,
    Camera,
    Connector,
    Device,
    DistanceSensor,
    Emitter,
    Gyro,
    LightSensor,
    Motor,
    PositionSensor,
    Receiver,
)
from .errors import WebotsError
from .robot import Robot

__all__ = [
    "LED",
    "Accelerometer",
    "Camera",
    "Connector",
    "Device",
    "DistanceSensor",
    "Emitter",
    "Gyro",
    "LightSensor",
    "Motor",
    "PositionSensor",
    "Receiver",
    "Robot",
    "WebotsError",
]
