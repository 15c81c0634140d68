"""The e-puck's devices, by their Webots names, with Webots' units and sampling semantics.

Each class is the Webots class of the same name as a controller script uses it
(``robot.getDevice("ps0")``, ``LED("led1")``), written from Webots' reference manual. A
sensor samples every period it was enabled with, its first value one period after
``enable`` (NaN before); reading it twice between two steps gives one value. A command
(a velocity, a packet, a lock) takes effect at the next ``robot.step``. The values come
from the robot's Perceptions (docs/webots.md, "The devices and their sources").
"""

from __future__ import annotations

import math
import struct
from typing import TYPE_CHECKING, Any

import numpy as np

from ..config import EPUCK_IR_TABLE
from ..contract import Kind
from . import render
from .errors import WebotsError

if TYPE_CHECKING:
    from .link import RobotLink, SampleGroup

NAN = math.nan
INF = math.inf

#: The e-puck's wheel motors' limit (rad/s): Webots' e-puck (version 1) ``maxVelocity``.
MAX_VELOCITY = 6.28
#: Webots' default proportional gain of a motor's position controller (``controlPID``).
POSITION_GAIN = 10.0
#: The wheel encoders' resolution (rad): the e-puck's stepper motors, 1000 steps a turn.
ENCODER_RESOLUTION = 0.00628
#: The ground sensors' response (m from the floor, counts), Webots' e-puck ground-sensor
#: model (facts/webots-epuck-api.md).
GROUND_TABLE = ((0.0, 1000.0), (0.016, 300.0))
#: Where the ground sensors sit under the body (m; x forward, y left): gs0 left, gs1 in
#: the middle, gs2 right, across the front. Ours, not measured: a centimetre apart, 3 cm
#: ahead of the centre, within the body's 3.5 cm radius.
GROUND_POINTS = ((0.03, 0.01), (0.03, 0.0), (0.03, -0.01))
#: Standard gravity (m/s²): the accelerometer's z axis reads it at rest.
GRAVITY = 9.81
#: The light sensors' noise (relative standard deviation): the e-puck model's.
LIGHT_NOISE = 0.01
#: The e-puck2's time-of-flight sensor: its range (m) and reading there (mm).
TOF_RANGE = 2.0
TOF_MAX = 2000.0


class Device:
    """Any device. ``Device(name)`` (or a subclass) gives the current robot's device."""

    _link: RobotLink
    _name: str

    def __new__(cls, name: str = "", *args: Any, **kwargs: Any):
        """The current robot's device of this name (Webots' ``LED("led1")``)."""
        from .link import current

        device = current().devices.get(name)
        if device is None or not isinstance(device, cls):
            raise WebotsError(f"this e-puck has no {cls.__name__} named {name!r}")
        return device

    def __init__(self, name: str = "", *args: Any, **kwargs: Any):
        pass  # a device is made by its robot (_make); Device(name) finds it

    @classmethod
    def _make(cls, link: RobotLink, name: str, **settings: Any):
        device = object.__new__(cls)
        device._link = link
        device._name = name
        device._setup(**settings)
        return device

    def _setup(self, **settings: Any) -> None:
        pass

    def getName(self) -> str:
        """The device's name."""
        return self._name

    def getModel(self) -> str:
        """The device's model (the e-puck's devices have none)."""
        return ""

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self._name!r} of {self._link.name}>"


class _Sampled(Device):
    """A sensor: ``enable(period)``, ``disable()``, ``getSamplingPeriod()``."""

    _group: SampleGroup | None
    #: Whether a sample must be taken at its instant (it reads senses that go stale).
    EAGER = False

    def _setup(self, **settings: Any) -> None:
        self._group = None
        self._value: Any = None
        self._setup_sensor(**settings)

    def _setup_sensor(self, **settings: Any) -> None:
        pass

    def enable(self, samplingPeriod: int) -> None:
        """Sample every ``samplingPeriod`` ms; the first value comes one period later."""
        self._link.enable(self, samplingPeriod)

    def disable(self) -> None:
        """Stop sampling."""
        self._link.disable(self)

    def getSamplingPeriod(self) -> int:
        """The period given to ``enable``, 0 when disabled."""
        return 0 if self._group is None else self._group.period

    def _sample(self, perception: Any) -> None:
        """Take a sample now (eager sensors)."""


class DistanceSensor(_Sampled):
    """An infrared proximity sensor of the e-puck's ring (``ps0``-``ps7``).

    Its reading is the Perception's raw count (``proximity_raw``): Webots' e-puck lookup
    table with its noise, on the real ring (``sensors.ring = epuck``).
    """

    GENERIC, INFRA_RED, SONAR, LASER = 0, 1, 2, 3

    def _setup_sensor(self, index: int = 0, **_: Any) -> None:
        # Webots numbers the ring clockwise from the front right; the Perception's ring is
        # counter-clockwise from the front left (config.EPUCK_RING).
        self._index = 7 - index

    def getValue(self) -> float:
        """The last sample (ADC counts, about 67 with nothing within 7 cm), NaN before one."""
        g = self._group
        if g is None or g.snap is None:
            return NAN
        return g.snap.proximity_raw[self._index]

    def getMaxValue(self) -> float:
        """The table's largest reading."""
        return max(row[1] for row in EPUCK_IR_TABLE)

    def getMinValue(self) -> float:
        """The table's smallest reading."""
        return min(row[1] for row in EPUCK_IR_TABLE)

    def getAperture(self) -> float:
        """The sensor's aperture (rad): one ray of Webots' e-puck model."""
        return 0.1

    def getLookupTable(self) -> list[float]:
        """The lookup table, flattened by rows of (distance, reading, noise)."""
        return [v for row in EPUCK_IR_TABLE for v in row]

    def getType(self) -> int:
        """``INFRA_RED``."""
        return self.INFRA_RED


class GroundSensor(DistanceSensor):
    """A ground sensor of the e-puck's extension (``gs0``-``gs2``): the floor's grey level.

    Webots' infrared rule: the distance to the floor divided by the reflection factor
    0.2 + 0.8 grey goes through the sensor's table (:data:`GROUND_TABLE`), so white floor
    reads high and the dark sinks low.
    """

    EAGER = True

    def _setup_sensor(self, index: int = 0, **_: Any) -> None:
        self._point = GROUND_POINTS[index]

    def _sample(self, perception: Any) -> None:
        senses = perception.senses
        cell = senses.cell
        kind = senses.floor([(self._point[0] / cell, self._point[1] / cell)])[0]
        p = self._link.params
        level = p.sink_grey if kind else p.floor_grey
        gap = p.ground_height / (0.2 + 0.8 * level)
        xs, ys = zip(*GROUND_TABLE, strict=True)
        self._value = float(np.interp(gap, xs, ys))

    def getValue(self) -> float:
        """The last sample (counts), NaN before one."""
        return NAN if self._value is None else self._value

    def getMaxValue(self) -> float:  # noqa: D102
        return max(r[1] for r in GROUND_TABLE)

    def getMinValue(self) -> float:  # noqa: D102
        return min(r[1] for r in GROUND_TABLE)

    def getLookupTable(self) -> list[float]:  # noqa: D102
        return [v for row in GROUND_TABLE for v in (*row, 0.0)]


class RangeSensor(DistanceSensor):
    """The e-puck2's forward time-of-flight sensor (``tof``): mm to what lies ahead, to 2 m."""

    EAGER = True

    def _sample(self, perception: Any) -> None:
        senses = perception.senses
        cell = senses.cell
        kind, t, _ = senses.rays(np.zeros(1), TOF_RANGE / cell + 0.5)
        gap = (float(t[0]) - 0.5) * cell  # from the body's front (radius half a cell)
        self._value = TOF_MAX if not math.isfinite(gap) else min(max(gap, 0.0), TOF_RANGE) * 1000.0

    def getValue(self) -> float:
        """The last sample (mm), NaN before one."""
        return NAN if self._value is None else self._value

    def getMaxValue(self) -> float:  # noqa: D102
        return TOF_MAX

    def getMinValue(self) -> float:  # noqa: D102
        return 0.0

    def getLookupTable(self) -> list[float]:  # noqa: D102
        return [0.0, 0.0, 0.0, TOF_RANGE, TOF_MAX, 0.0]

    def getType(self) -> int:  # noqa: D102
        return self.LASER


class LightSensor(_Sampled):
    """A light sensor of the ring (``ls0``-``ls7``): a constant ambient level with its noise.

    There is no lighting model: every sample is ``webots.ambient_light`` with the e-puck
    model's 1 % noise (docs/webots.md, "What differs").
    """

    def _setup_sensor(self, index: int = 0, **_: Any) -> None:
        self._stamp = -1

    def getValue(self) -> float:
        """The last sample (counts), NaN before one."""
        g = self._group
        if g is None or g.snap is None:
            return NAN
        if self._stamp != g.stamp:  # a new sample: draw its noise once
            self._stamp = g.stamp
            level = self._link.params.ambient_light
            noisy = level * (1.0 + LIGHT_NOISE * float(self._link.rng.standard_normal()))
            self._value = min(max(noisy, 0.0), 4095.0)
        return self._value

    def getLookupTable(self) -> list[float]:
        """The e-puck model's table as this emulation reads it: the ambient level only."""
        return [0.0, self._link.params.ambient_light, LIGHT_NOISE]


class PositionSensor(_Sampled):
    """A wheel encoder (``left wheel sensor``, ``right wheel sensor``): radians turned.

    From the wheel's measured rolling (the ``wheels`` sense, with ``physics.odometry_noise``),
    over the wheel's radius, to the encoder's resolution.
    """

    EAGER = True
    ROTATIONAL, LINEAR = 0, 1

    def _setup_sensor(self, side: int = 0, **_: Any) -> None:
        self._side = side
        self.motor: Motor | None = None

    def _sample(self, perception: Any) -> None:
        senses = perception.senses
        angle = senses.wheels()[self._side] / senses.wheel_radius
        self._value = round(angle / ENCODER_RESOLUTION) * ENCODER_RESOLUTION

    def getValue(self) -> float:
        """The last sample (rad), NaN before one."""
        return NAN if self._value is None else self._value

    def getType(self) -> int:
        """``ROTATIONAL``."""
        return self.ROTATIONAL

    def getMotor(self) -> Motor | None:
        """The motor of this wheel."""
        return self.motor

    def getBrake(self) -> None:
        """The e-puck's wheels have no brake device."""
        return None


class Motor(Device):
    """A wheel motor (``left wheel motor``, ``right wheel motor``).

    It starts in position control at position 0 (so it holds still);
    ``setPosition(float('inf'))`` switches it to velocity control. A velocity beyond
    ``getMaxVelocity()`` is clamped, with Webots' warning.
    """

    ROTATIONAL, LINEAR = 0, 1

    def _setup(self, side: int = 0, sensor: PositionSensor | None = None, **_: Any) -> None:
        self._side = side
        self._sensor = sensor
        self._target = 0.0
        self._velocity = MAX_VELOCITY
        self._acceleration = -1.0

    def setPosition(self, position: float) -> None:
        """A target angle (rad) for position control, or ``inf`` for velocity control."""
        self._target = float(position)
        self._link.motors_changed()

    def getTargetPosition(self) -> float:
        """The target angle (rad; ``inf`` in velocity control)."""
        return self._target

    def setVelocity(self, velocity: float) -> None:
        """The velocity (rad/s): the wheel's speed, or in position control its limit."""
        v = float(velocity)
        if not -MAX_VELOCITY <= v <= MAX_VELOCITY:
            self._clamp(v)
            v = math.copysign(MAX_VELOCITY, v)
        self._velocity = v

    def _clamp(self, v: float) -> None:
        self._link.warn(
            f"Motor {self._name!r}: setVelocity({v:g}) is beyond its maxVelocity "
            f"{MAX_VELOCITY}; set to {math.copysign(MAX_VELOCITY, v):g}"
        )

    def getVelocity(self) -> float:
        """The velocity set (rad/s)."""
        return self._velocity

    def getMaxVelocity(self) -> float:
        """The e-puck's wheel limit (rad/s)."""
        return MAX_VELOCITY

    def setAcceleration(self, acceleration: float) -> None:
        """Kept, not modelled: the body's motors have their own force (``physics``)."""
        self._acceleration = float(acceleration)

    def getAcceleration(self) -> float:  # noqa: D102
        return self._acceleration

    def setAvailableTorque(self, torque: float) -> None:
        """Not modelled (the body's motors have ``physics.drive_force``)."""

    def getType(self) -> int:
        """``ROTATIONAL``."""
        return self.ROTATIONAL

    def getPositionSensor(self) -> PositionSensor | None:
        """This wheel's encoder."""
        return self._sensor

    def getBrake(self) -> None:
        """The e-puck's wheels have no brake device."""
        return None

    def _speed(self, angle: float | None) -> float:
        """The wheel speed this motor commands (rad/s), given the wheel's angle (rad)."""
        if self._target == INF or self._target == -INF:
            return self._velocity
        error = self._target - (0.0 if angle is None else angle)
        limit = abs(self._velocity)
        return min(max(POSITION_GAIN * error, -limit), limit)

    @property
    def _velocity_mode(self) -> bool:
        return math.isinf(self._target)


class LED(Device):
    """An LED (``led0``-``led7`` on the ring, ``led8`` the body, ``led9`` the front)."""

    def _setup(self, **_: Any) -> None:
        self._value = 0

    def set(self, value: int) -> None:
        """Switch it: 0 off, anything else on (an RGB LED takes 0xRRGGBB)."""
        self._value = int(value)
        self._link.leds[int(self._name[3:])] = self._value

    def get(self) -> int:
        """The value last set."""
        return self._value


class Accelerometer(_Sampled):
    """The accelerometer (m/s², x forward, y left, z up; gravity on z)."""

    EAGER = True

    def _sample(self, perception: Any) -> None:
        ax, ay, _ = perception.senses.motion()
        self._value = [float(ax), float(ay), GRAVITY]

    def getValues(self) -> list[float]:
        """The last sample, NaNs before one."""
        return [NAN, NAN, NAN] if self._value is None else list(self._value)

    def getLookupTable(self) -> list[float]:  # noqa: D102
        return []


class Gyro(_Sampled):
    """The gyro (rad/s about x forward, y left, z up): the body turns about z only."""

    EAGER = True

    def _sample(self, perception: Any) -> None:
        self._value = [0.0, 0.0, float(perception.senses.motion()[2])]

    def getValues(self) -> list[float]:
        """The last sample, NaNs before one."""
        return [NAN, NAN, NAN] if self._value is None else list(self._value)

    def getLookupTable(self) -> list[float]:  # noqa: D102
        return []


class Camera(_Sampled):
    """The e-puck camera (``camera``): a 52 x 39 BGRA image rendered from the scene.

    Each pixel column shows what the camera ray of that column meets first (``render``).
    """

    EAGER = True

    def _setup_sensor(self, **_: Any) -> None:
        self._lens = render.Lens()
        self._image: np.ndarray | None = None
        self._bytes: bytes | None = None

    def _sample(self, perception: Any) -> None:
        senses = perception.senses
        cell = senses.cell
        p = self._link.params
        lens = self._lens
        kind, t, wall = senses.rays(lens.bearings, p.camera_range / cell)
        floor = senses.floor_along(lens.bearings, lens.floor_distances(render.CAMERA_HEIGHT, cell))
        self._image = render.render(
            lens,
            kind,
            t,
            wall,
            floor,
            cell,
            self._link.item_height,
            render.grey(p.floor_grey),
            render.grey(p.sink_grey),
        )
        self._bytes = None

    def getImage(self) -> bytes | None:
        """The last image: height x width x 4 bytes, BGRA, row by row; None before one."""
        if self._image is None:
            return None
        if self._bytes is None:
            self._bytes = self._image.tobytes()
        return self._bytes

    def getImageArray(self) -> list | None:
        """The last image as ``[x][y][RGB]`` lists (Webots' layout); None before one."""
        if self._image is None:
            return None
        return self._image[:, :, 2::-1].transpose(1, 0, 2).tolist()

    def getWidth(self) -> int:  # noqa: D102
        return self._lens.width

    def getHeight(self) -> int:  # noqa: D102
        return self._lens.height

    def getFov(self) -> float:
        """The horizontal field of view (rad)."""
        return self._lens.fov

    def saveImage(self, filename: str, quality: int = 100) -> int:
        """Write the last image as a PNG; 0 on success, -1 without an image."""
        if self._image is None:
            return -1
        import matplotlib.image

        matplotlib.image.imsave(filename, np.ascontiguousarray(self._image[:, :, 2::-1]))
        return 0

    @staticmethod
    def imageGetRed(image: bytes, width: int, x: int, y: int) -> int:
        """The red of pixel (x, y) of a ``getImage`` image."""
        return image[4 * (y * width + x) + 2]

    @staticmethod
    def imageGetGreen(image: bytes, width: int, x: int, y: int) -> int:
        """The green of pixel (x, y)."""
        return image[4 * (y * width + x) + 1]

    @staticmethod
    def imageGetBlue(image: bytes, width: int, x: int, y: int) -> int:
        """The blue of pixel (x, y)."""
        return image[4 * (y * width + x)]

    @staticmethod
    def imageGetGray(image: bytes, width: int, x: int, y: int) -> int:
        """The mean of pixel (x, y)'s red, green and blue."""
        i = 4 * (y * width + x)
        return (image[i] + image[i + 1] + image[i + 2]) // 3

    imageGetGrey = imageGetGray


class Emitter(Device):
    """The radio emitter (``emitter``): packets to the receivers in range, one step later.

    Its range and its largest range are ``sensors.comm_radius``; a packet is never heard
    by its own robot.
    """

    CHANNEL_BROADCAST = -1

    def _setup(self, channel: int = 1, **_: Any) -> None:
        self._channel = channel
        self._range: float | None = None  # None: the radio's whole range

    def send(self, message: str | bytes | list | tuple) -> int:
        """Queue a packet: a string (UTF-8), bytes, or a list of numbers (as doubles)."""
        if isinstance(message, str):
            data = message.encode("utf-8")
        elif isinstance(message, bytes | bytearray | memoryview):
            data = bytes(message)
        elif isinstance(message, list | tuple) and all(
            isinstance(v, int | float) and not isinstance(v, bool) for v in message
        ):
            data = struct.pack(f"<{len(message)}d", *message)
        else:
            raise TypeError("Emitter.send takes a str, bytes or a list of numbers")
        if not data:
            raise WebotsError("Emitter.send: a packet has at least one byte")
        self._link.packets.append((self._channel, self.getRange(), data))
        return 1

    def setChannel(self, channel: int) -> None:  # noqa: D102
        self._channel = int(channel)

    def getChannel(self) -> int:  # noqa: D102
        return self._channel

    def setRange(self, range: float) -> None:
        """The range (m); -1 or more than the radio reaches: the radio's whole range."""
        r = float(range)
        top = self._link.radio_range
        self._range = None if r < 0 or r >= top else r

    def getRange(self) -> float:
        """The range (m)."""
        return self._link.radio_range if self._range is None else self._range

    def getBufferSize(self) -> int:
        """-1: unlimited."""
        return -1


class Packet:
    """One received packet: its bytes, where it came from and how strong it was."""

    __slots__ = ("data", "direction", "strength")

    def __init__(self, data: bytes, direction: list[float], strength: float):
        self.data, self.direction, self.strength = data, direction, strength


class Receiver(_Sampled):
    """The radio receiver (``receiver``): a queue of packets, with direction and strength.

    Packets arrive from every robot's emitter within its range (one basic step after the
    send) and, on their channels, from the sinks' beacons (our extension: docs/webots.md,
    "The gripper and the sinks"). The signal strength is 1 / r² (r in m), the direction a
    unit vector in the receiver's frame (x forward, y left, z up).
    """

    CHANNEL_BROADCAST = -1
    EAGER = True

    def _setup_sensor(self, channel: int = 1, **_: Any) -> None:
        self._channel = channel
        self._queue: list[Packet] = []
        self._incoming: list[Packet] = []

    def _hears(self, channel: int) -> bool:
        return self._channel == -1 or channel == -1 or channel == self._channel

    def _collect(self, perception: Any, cell: float, sinks: tuple[tuple[int, bytes], ...]) -> None:
        """Queue this instant's packets (every tick while enabled)."""
        for m in perception.messages:
            if not isinstance(m.payload, tuple):
                continue
            r = m.distance * cell
            for channel, reach, data in m.payload:
                if self._hears(channel) and r <= reach + 1e-12:
                    self._incoming.append(_packet(data, m.bearing, r))
        for (channel, data), beacon in zip(
            sinks, (perception.sink_p, perception.sink_np), strict=True
        ):
            if self._hears(channel):
                self._incoming.append(_packet(data, beacon.bearing, beacon.distance * cell))

    def _sample(self, perception: Any) -> None:
        self._queue.extend(self._incoming)
        self._incoming.clear()

    def disable(self) -> None:  # noqa: D102
        super().disable()
        self._incoming.clear()

    def getQueueLength(self) -> int:
        """Packets waiting."""
        return len(self._queue)

    def nextPacket(self) -> None:
        """Drop the head packet."""
        self._head()
        del self._queue[0]

    def _head(self) -> Packet:
        if not self._queue:
            raise WebotsError("Receiver: the queue is empty (check getQueueLength first)")
        return self._queue[0]

    def getBytes(self) -> bytes:
        """The head packet's bytes."""
        return self._head().data

    def getString(self) -> str:
        """The head packet as text (UTF-8, a trailing NUL dropped)."""
        return self._head().data.rstrip(b"\0").decode("utf-8", errors="replace")

    def getFloats(self) -> list[float]:
        """The head packet as doubles."""
        data = self._head().data
        return list(struct.unpack(f"<{len(data) // 8}d", data[: len(data) // 8 * 8]))

    def getInts(self) -> list[int]:
        """The head packet as 32-bit integers."""
        data = self._head().data
        return list(struct.unpack(f"<{len(data) // 4}i", data[: len(data) // 4 * 4]))

    def getBools(self) -> list[bool]:
        """The head packet as booleans, one a byte."""
        return [b != 0 for b in self._head().data]

    def getData(self) -> bytes:
        """The head packet's bytes, as releases before R2023a return them (deprecated)."""
        self._link.deprecated("Receiver.getData", "Receiver.getBytes or Receiver.getString")
        return self._head().data

    def getDataSize(self) -> int:
        """The head packet's size in bytes."""
        return len(self._head().data)

    def getSignalStrength(self) -> float:
        """1 / r² of the head packet (r: the distance between emitter and receiver, m)."""
        return self._head().strength

    def getEmitterDirection(self) -> list[float]:
        """The head packet's direction: a unit vector in the receiver's frame."""
        return list(self._head().direction)

    def setChannel(self, channel: int) -> None:  # noqa: D102
        self._channel = int(channel)

    def getChannel(self) -> int:  # noqa: D102
        return self._channel


def _packet(data: bytes, bearing: float, r: float) -> Packet:
    strength = 1.0 / (r * r) if r > 0 else INF
    return Packet(data, [math.cos(bearing), math.sin(bearing), 0.0], strength)


class Connector(_Sampled):
    """The gripper, as a Webots Connector named ``gripper`` (our extension).

    ``getPresence()`` is 1 while an item is within the gripper's reach in front of the
    robot (or held), 0 otherwise, -1 before its first sample. ``lock()`` grips the item in
    reach at the next step (of the robot's own item type first when both kinds are in
    reach); ``unlock()`` lets it go, which delivers it at its own sink and does nothing
    elsewhere (an item is put down only into its sink). ``isLocked()`` tells whether the
    gripper holds an item now. These are the task's grip rules (docs/webots.md).
    """

    def enablePresence(self, samplingPeriod: int) -> None:
        """Sample the presence every ``samplingPeriod`` ms."""
        self.enable(samplingPeriod)

    def disablePresence(self) -> None:  # noqa: D102
        self.disable()

    def getPresenceSamplingPeriod(self) -> int:  # noqa: D102
        return self.getSamplingPeriod()

    def getPresence(self) -> int:
        """1: an item in reach (or held); 0: none; -1 before the first sample."""
        g = self._group
        if g is None or g.snap is None:
            return -1
        p = g.snap
        return 1 if p.loadable or p.carrying is not Kind.NOTHING else 0

    def lock(self) -> None:
        """Grip the item in reach at the next step."""
        self._link.lock = True
        self._link.unlock = False

    def unlock(self) -> None:
        """Let the held item go at the next step (delivered only at its own sink)."""
        self._link.unlock = True
        self._link.lock = False

    def isLocked(self) -> bool:
        """Whether the gripper holds an item now."""
        p = self._link.perception
        return p is not None and p.carrying is not Kind.NOTHING
