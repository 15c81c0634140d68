"""One robot's emulated Webots process: its clock, devices, samples and pending commands.

A :class:`RobotLink` is what ties a script's ``Robot`` to its body. Every basic time step
(one physics tick) it takes the robot's Perception, lets each enabled sensor sample when
its period is due, and gathers what the script commanded since the last step into the
:class:`~epuck_swarm.contract.Action` of the next tick (wheel speeds, a grip, a release,
the packets sent).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from ..contract import Action, Kind
from . import devices as dev
from .errors import WebotsError

if TYPE_CHECKING:
    from .params import WebotsParams
    from .runtime import ScriptSwarm

_new_tuple = tuple.__new__
_NO_GRIP = Kind.NOTHING
#: What a stopped robot does: both wheels at 0.
STOPPED = _new_tuple(Action, (None, 1.0, True, _NO_GRIP, False, None, None, (0.0, 0.0)))

#: The robot whose script runs now (set by the runtime around each resume).
_CURRENT: list[RobotLink | None] = [None]


def current() -> RobotLink:
    """The robot whose script is running; an error outside a Webots run."""
    link = _CURRENT[0]
    if link is None:
        raise WebotsError(
            "the Webots controller API works only inside an epuck-swarm Webots run "
            "(epuck-swarm run --webots SCRIPT.py)"
        )
    return link


def robot_name(index: int) -> str:
    """Webots' names for a world's e-pucks: ``e-puck``, ``e-puck(1)``, ``e-puck(2)``, ..."""
    return "e-puck" if index == 0 else f"e-puck({index})"


class SampleGroup:
    """Sensors enabled at one instant with one period: they sample together.

    Attributes:
        period: the sampling period (ms).
        next: when the next sample is due (ms of the robot's clock).
        snap: the Perception of the last sample (None before the first).
        stamp: how many samples were taken.
        members: the sensors of the group; ``eager`` those that measure at the sample.
    """

    __slots__ = ("period", "next", "snap", "stamp", "members", "eager")

    def __init__(self, period: int, due: int):
        self.period, self.next = period, due
        self.snap: Any = None
        self.stamp = 0
        self.members: list[Any] = []
        self.eager: list[Any] = []


class RobotLink:
    """One robot's emulated controller process (see the module docstring).

    Args:
        swarm: the run's scripts.
        index: the robot's index.
        item_type: its initial item type (its ``customData``).
        rng: its own generator (the light sensors' noise).
        params: the run's Webots parameters.
    """

    def __init__(
        self,
        swarm: ScriptSwarm,
        index: int,
        item_type: Kind,
        rng: np.random.Generator,
        params: WebotsParams,
    ):
        self.swarm = swarm
        self.index = index
        self.name = robot_name(index)
        self.item_type = item_type
        self.custom_data = item_type.name
        self.rng = rng
        self.params = params
        self.basic = params.basic_time_step
        self.tick = -1
        self.perception: Any = None
        self.groups: list[SampleGroup] = []
        self.receivers: list[dev.Receiver] = []
        self.leds = [0] * 10
        self.packets: list[tuple[int, float, bytes]] = []
        self.lock = False
        self.unlock = False
        self.sleep = 0
        self.action = STOPPED
        self._position_mode = True
        self.robot: Any = None
        self.greenlet: Any = None
        self.parent: Any = None
        self.console: Any = None
        #: Set at the run's end: ``step`` returns -1.
        self.ended = False
        self.steps_after_end = 0
        #: Why the robot stopped (None while its script runs).
        self.stopped: str | None = None
        self.fault_line: str | None = None
        self.cell = 0.07
        self.radio_range = math.inf
        self.item_height = 0.035
        self._sinks: tuple[tuple[int, bytes], ...] = (
            (params.sink_channel_p, b"P"),
            (params.sink_channel_np, b"NP"),
        )
        self.devices = _devices(self)
        self.device_list = list(self.devices.values())

    # --- the clock -------------------------------------------------------------------

    @property
    def now(self) -> int:
        """The robot's clock (ms)."""
        return max(self.tick, 0) * self.basic

    def on_tick(self, perception: Any) -> None:
        """A new instant: take it, and let the receivers and the due sensors sample."""
        self.tick += 1
        self.perception = perception
        if self.tick == 0:
            self._body(perception)
        if self.receivers:
            for r in self.receivers:
                r._collect(perception, self.cell, self._sinks)
        now = self.tick * self.basic
        for g in self.groups:
            if now >= g.next:
                g.snap = perception
                g.stamp += 1
                for d in g.eager:
                    d._sample(perception)
                while g.next <= now:
                    g.next += g.period

    def _body(self, perception: Any) -> None:
        senses = perception.senses
        self.cell = senses.cell
        self.radio_range = senses.radio_range * senses.cell
        self.item_height = senses.item_size * senses.cell

    # --- sensors ----------------------------------------------------------------------

    def enable(self, device: Any, period: Any) -> None:
        """``device.enable(period)``: join (or start) the group sampling with it."""
        if isinstance(period, bool) or not isinstance(period, int | float) or period != int(period):
            raise WebotsError(f"{device.getName()}.enable({period!r}): a period in whole ms")
        period = int(period)
        if period <= 0:
            raise WebotsError(f"{device.getName()}.enable({period}): a period above 0 ms")
        self.disable(device)
        due = self.now + period
        group = next((g for g in self.groups if g.period == period and g.next == due), None)
        if group is None:
            group = SampleGroup(period, due)
            self.groups.append(group)
        group.members.append(device)
        if device.EAGER:
            group.eager.append(device)
        device._group = group
        if isinstance(device, dev.Receiver):
            self.receivers.append(device)

    def disable(self, device: Any) -> None:
        """``device.disable()``."""
        group = device._group
        if group is None:
            return
        group.members.remove(device)
        if device in group.eager:
            group.eager.remove(device)
        if not group.members:
            self.groups.remove(group)
        device._group = None
        device._value = None
        if device in self.receivers:
            self.receivers.remove(device)

    # --- commands ---------------------------------------------------------------------

    def motors_changed(self) -> None:
        """A motor's mode or target changed: whether a held step must steer each tick."""
        left, right = self.devices["left wheel motor"], self.devices["right wheel motor"]
        self._position_mode = not (left._velocity_mode and right._velocity_mode)

    def _wheels(self) -> tuple[float, float]:
        left, right = self.devices["left wheel motor"], self.devices["right wheel motor"]
        if not self._position_mode:
            return (left._velocity, right._velocity)
        senses = self.perception.senses
        rolled = senses.wheels()
        r = senses.wheel_radius
        return (left._speed(rolled[0] / r), right._speed(rolled[1] / r))

    def commit(self, ticks: int) -> None:
        """``robot.step``: the commands since the last step become the next ticks' action."""
        self.sleep = ticks
        wheels = self._wheels()
        grip = self._grip() if self.lock else _NO_GRIP
        broadcast = tuple(self.packets) if self.packets else None
        self.action = _new_tuple(
            Action, (None, 1.0, True, grip, self.unlock, broadcast, None, wheels)
        )
        if self.packets:
            self.packets = []
        self.lock = self.unlock = False

    def hold(self) -> Action:
        """A tick of a step still running: the same wheels, steered again in position control.

        The step's grip, release and packets went with its first tick.
        """
        wheels = self._wheels() if self._position_mode else self.action.wheels
        return _new_tuple(Action, (None, 1.0, True, _NO_GRIP, False, None, None, wheels))

    def _grip(self) -> Kind:
        loadable = self.perception.loadable
        if not loadable:
            return _NO_GRIP
        if self.item_type in loadable:
            return self.item_type
        return next(iter(loadable))

    # --- diagnostics ------------------------------------------------------------------

    def warn(self, message: str) -> None:
        """A warning of the emulated API, on this robot's console (once a run)."""
        self.swarm.warn(self, message)

    def deprecated(self, old: str, new: str) -> None:
        """A deprecated call: it works, with one line saying what replaces it."""
        self.warn(f"{old} is deprecated: use {new}")


def _devices(link: RobotLink) -> dict[str, Any]:
    """Every device of the e-puck model (and the gripper), by its Webots name."""
    out: dict[str, Any] = {}
    sensors = []
    for side, which in enumerate(("left", "right")):
        sensor = dev.PositionSensor._make(link, f"{which} wheel sensor", side=side)
        motor = dev.Motor._make(link, f"{which} wheel motor", side=side, sensor=sensor)
        sensor.motor = motor
        out[motor.getName()] = motor
        sensors.append(sensor)
    for sensor in sensors:
        out[sensor.getName()] = sensor
    for i in range(8):
        out[f"ps{i}"] = dev.DistanceSensor._make(link, f"ps{i}", index=i)
    for i in range(8):
        out[f"ls{i}"] = dev.LightSensor._make(link, f"ls{i}", index=i)
    for i in range(10):
        out[f"led{i}"] = dev.LED._make(link, f"led{i}")
    out["camera"] = dev.Camera._make(link, "camera")
    out["accelerometer"] = dev.Accelerometer._make(link, "accelerometer")
    out["gyro"] = dev.Gyro._make(link, "gyro")
    out["tof"] = dev.RangeSensor._make(link, "tof")
    for i in range(3):
        out[f"gs{i}"] = dev.GroundSensor._make(link, f"gs{i}", index=i)
    out["emitter"] = dev.Emitter._make(link, "emitter")
    out["receiver"] = dev.Receiver._make(link, "receiver")
    out["gripper"] = dev.Connector._make(link, "gripper")
    return out
