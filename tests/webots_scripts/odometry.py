# Dead reckoning from the wheel encoders: the robot drives a fixed pattern (straight, then
# an arc) and integrates its pose from the position sensors; it publishes the estimate in
# its customData as "x y theta" (metres, radians), in the frame it started in.
import math

from controller import Robot

WHEEL_RADIUS = 0.0205
AXLE = 0.053
TIME_STEP = 32

robot = Robot()
left = robot.getDevice("left wheel motor")
right = robot.getDevice("right wheel motor")
left_sensor = left.getPositionSensor()
right_sensor = robot.getDevice("right wheel sensor")
left_sensor.enable(TIME_STEP)
right_sensor.enable(TIME_STEP)
left.setPosition(float("inf"))
right.setPosition(float("inf"))

x = y = theta = 0.0
last = None
steps = 0
while robot.step(TIME_STEP) != -1:
    angles = (left_sensor.getValue(), right_sensor.getValue())
    if last is not None:
        dl = (angles[0] - last[0]) * WHEEL_RADIUS
        dr = (angles[1] - last[1]) * WHEEL_RADIUS
        d = (dl + dr) / 2
        dtheta = (dr - dl) / AXLE
        x += d * math.cos(theta + dtheta / 2)
        y += d * math.sin(theta + dtheta / 2)
        theta += dtheta
    last = angles
    steps += 1
    if steps < 40:
        left.setVelocity(3.0)
        right.setVelocity(3.0)
    else:
        left.setVelocity(2.0)
        right.setVelocity(3.0)
    robot.setCustomData(f"{x} {y} {theta}")
