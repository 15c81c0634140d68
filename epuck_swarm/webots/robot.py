"""Webots' ``Robot`` class, as a controller script sees it on an emulated e-puck.

``Robot()`` binds to the robot whose script is running. ``step(ms)`` hands the commands
given since the last step to the body and suspends the script until the world has advanced
``ms`` (a multiple of the basic time step); it returns -1 once the run is over. The typed
getters that Webots deprecated in R2021a (``getMotor``, ``getDistanceSensor``, ...) still
work and say so once.
"""

from __future__ import annotations

from typing import Any

from . import devices as dev
from .errors import ScriptEnded, WebotsError
from .link import current

#: How many more times ``step`` returns -1 after the run's end before the script is ended
#: (a loop that ignores -1 would otherwise spin until its second of grace is out).
STEPS_AFTER_END = 10

#: The typed getters Webots deprecated for ``getDevice``, and the class each returns.
TYPED_GETTERS: dict[str, type] = {
    "getAccelerometer": dev.Accelerometer,
    "getCamera": dev.Camera,
    "getConnector": dev.Connector,
    "getDistanceSensor": dev.DistanceSensor,
    "getEmitter": dev.Emitter,
    "getGyro": dev.Gyro,
    "getLED": dev.LED,
    "getLed": dev.LED,
    "getLightSensor": dev.LightSensor,
    "getMotor": dev.Motor,
    "getPositionSensor": dev.PositionSensor,
    "getReceiver": dev.Receiver,
}


class Robot:
    """The robot a controller script runs on (one per script: one per robot)."""

    def __init__(self) -> None:
        link = current()
        if link.robot is not None:
            link.warn("only one Robot instance can run per controller; this one shares it")
        link.robot = self
        self._link = link

    def step(self, duration: int | None = None) -> int:
        """Run the world ``duration`` ms (default: the basic time step); -1 when it is over.

        Raises:
            WebotsError: for a duration that is not a positive multiple of the basic step.
        """
        link = self._link
        if link.ended:
            link.steps_after_end += 1
            if link.steps_after_end > STEPS_AFTER_END:
                raise ScriptEnded
            return -1
        basic = link.basic
        if duration is None or (duration == basic and type(duration) is int):
            link.commit(1)  # the common step, of one basic time step
            link.parent.switch()
            return -1 if link.ended else 0
        if (
            isinstance(duration, bool)
            or not isinstance(duration, int | float)
            or duration != int(duration)
            or duration <= 0
            or int(duration) % basic
        ):
            raise WebotsError(
                f"Robot.step({duration!r}): the duration must be a positive multiple of the "
                f"basic time step, {basic} ms"
            )
        link.commit(int(duration) // basic)
        link.parent.switch()
        return -1 if link.ended else 0

    def getBasicTimeStep(self) -> float:
        """``WorldInfo.basicTimeStep`` (ms): ``webots.basic_time_step``."""
        return float(self._link.basic)

    def getTime(self) -> float:
        """The simulated time (s)."""
        return self._link.now / 1000.0

    def getName(self) -> str:
        """``e-puck`` for the first robot, then ``e-puck(1)``, ``e-puck(2)``, ..."""
        return self._link.name

    def getCustomData(self) -> str:
        """The robot's ``customData``: its initial item type, ``P`` or ``NP``."""
        return self._link.custom_data

    def setCustomData(self, data: str) -> None:  # noqa: D102
        self._link.custom_data = str(data)

    def getModel(self) -> str:  # noqa: D102
        return "GCtronic e-puck"

    def getSupervisor(self) -> bool:
        """False: these robots are not supervisors."""
        return False

    def getSynchronization(self) -> bool:
        """True: every robot steps with the world."""
        return True

    def getDevice(self, name: str) -> Any:
        """The device named ``name``, or None (with a line on the console) if there is none."""
        device = self._link.devices.get(name)
        if device is None:
            self._link.warn(f"Robot.getDevice({name!r}): this e-puck has no such device")
        return device

    def getNumberOfDevices(self) -> int:  # noqa: D102
        return len(self._link.device_list)

    def getDeviceByIndex(self, index: int) -> Any:
        """The device at ``index`` of the robot's list, None out of range."""
        devices = self._link.device_list
        return devices[index] if 0 <= index < len(devices) else None

    def __getattr__(self, name: str) -> Any:
        kind = TYPED_GETTERS.get(name)
        if kind is None:
            raise AttributeError(f"'Robot' object has no attribute {name!r}")

        def typed(device_name: str) -> Any:
            link = self._link
            link.deprecated(f"Robot.{name}", "Robot.getDevice")
            device = self.getDevice(device_name)
            if device is not None and not isinstance(device, kind):
                link.warn(
                    f"Robot.{name}({device_name!r}): that device is a {type(device).__name__}"
                )
                return None
            return device

        return typed
