"""A foraging e-puck, written in Webots' controller style (docs/webots.md).

Each robot forages the item kind of its ``customData`` ("P" or "NP"): it looks for items of
that kind's colour with its camera, drives at the nearest, grips it with the ``gripper``
connector, follows its sink's beacon home (a receiver on the sink's channel hears the
beacon's direction) and lets the item go on the sink's dark floor (its ground sensors).
Obstacles are avoided with the infrared ring. Run it on a swarm with:

    epuck-swarm run --webots examples/webots/forager.py --steps 600
"""

import math
import random

from controller import Robot

TIME_STEP = 32
MAX_SPEED = 6.28
CRUISE = 0.6 * MAX_SPEED
OBSTACLE = 150.0  # infrared counts: something within about 3 cm
DARK = 500.0  # ground-sensor counts: the sinks' dark floor reads about 300
SINK_CHANNELS = {"P": 101, "NP": 102}  # the sinks' beacon channels (webots.sink_channel_*)


def is_target(red, green, blue, kind):
    """Whether a pixel shows an item of ``kind``: P items are red, NP items blue."""
    if kind == "P":
        return red > 150 and green < 110 and blue < 130
    return blue > 150 and red < 90


class Forager:
    """One robot's foraging loop: search, approach, grip, home, drop."""

    def __init__(self):
        self.robot = Robot()
        self.kind = self.robot.getCustomData()
        self.camera = self.robot.getDevice("camera")
        self.camera.enable(2 * TIME_STEP)
        self.width = self.camera.getWidth()
        self.height = self.camera.getHeight()
        self.gripper = self.robot.getDevice("gripper")
        self.gripper.enablePresence(TIME_STEP)
        self.receiver = self.robot.getDevice("receiver")
        self.receiver.setChannel(SINK_CHANNELS[self.kind])
        self.receiver.enable(TIME_STEP)
        self.ground = [self.robot.getDevice(f"gs{i}") for i in range(3)]
        self.proximity = [self.robot.getDevice(f"ps{i}") for i in range(8)]
        for sensor in self.ground + self.proximity:
            sensor.enable(TIME_STEP)
        self.left = self.robot.getDevice("left wheel motor")
        self.right = self.robot.getDevice("right wheel motor")
        for motor in (self.left, self.right):
            motor.setPosition(float("inf"))
            motor.setVelocity(0.0)
        self.turn = 0.0  # the random walk's current turn
        self.home = 0.0  # the bearing of the sink's beacon, as last heard

    def run(self):
        """Step until the simulation ends: search with an empty gripper, else home."""
        while self.robot.step(TIME_STEP) != -1:
            self.listen()
            if self.gripper.isLocked():
                self.go_home()
            else:
                self.search()

    def listen(self):
        """Keep the direction of the sink's beacon, as last heard."""
        while self.receiver.getQueueLength() > 0:
            x, y, _ = self.receiver.getEmitterDirection()
            self.home = math.atan2(y, x)
            self.receiver.nextPacket()

    def blob(self):
        """The bearing of the target-coloured pixels' centre (-1 left .. 1 right), or None.

        Only the horizon row is scanned: an item (3.5 cm high) stands taller than the
        camera (2.8 cm), so every item in view crosses it.
        """
        image = self.camera.getImage()
        if image is None:
            return None
        y = self.height // 2
        columns = []
        for x in range(self.width):
            r = self.camera.imageGetRed(image, self.width, x, y)
            g = self.camera.imageGetGreen(image, self.width, x, y)
            b = self.camera.imageGetBlue(image, self.width, x, y)
            if is_target(r, g, b, self.kind):
                columns.append(x)
        if not columns:
            return None
        centre = sum(columns) / len(columns)
        return (centre - (self.width - 1) / 2) / ((self.width - 1) / 2)

    def search(self):
        """Drive at an item of its kind in view and grip it; wander while none is."""
        seen = self.blob()
        if seen is not None and abs(seen) < 0.2 and self.gripper.getPresence() == 1:
            self.gripper.lock()
            self.drive(0.0, 0.0)
        elif seen is not None:
            self.drive(CRUISE * (1 + seen), CRUISE * (1 - seen))  # straight at it
        else:
            if random.random() < 0.05:
                self.turn = random.uniform(-0.5, 0.5)
            self.avoid(CRUISE * (1 + self.turn), CRUISE * (1 - self.turn))

    def go_home(self):
        """Follow the beacon home; on the dark floor, let the item go."""
        if min(s.getValue() for s in self.ground) < DARK:
            self.gripper.unlock()  # delivered if this is its own sink
        steer = max(-1.0, min(1.0, self.home / (math.pi / 2)))
        self.avoid(CRUISE * (1 - steer), CRUISE * (1 + steer))

    def avoid(self, left, right):
        """Drive at these wheel speeds unless the front sensors see an obstacle."""
        values = [s.getValue() for s in self.proximity]
        if max(values[0], values[1]) > OBSTACLE:  # something ahead on the right
            left, right = -0.5 * CRUISE, 0.5 * CRUISE
        elif max(values[6], values[7]) > OBSTACLE:  # ahead on the left
            left, right = 0.5 * CRUISE, -0.5 * CRUISE
        self.drive(left, right)

    def drive(self, left, right):
        """Set both wheels' speeds (rad/s), within the motors' limit."""
        self.left.setVelocity(max(-MAX_SPEED, min(MAX_SPEED, left)))
        self.right.setVelocity(max(-MAX_SPEED, min(MAX_SPEED, right)))


Forager().run()
