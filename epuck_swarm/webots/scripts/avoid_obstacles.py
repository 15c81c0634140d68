"""An e-puck obstacle avoider in Webots' controller style: the default Webots script.

Reads the eight infrared proximity sensors every basic time step and turns away from
whatever the four front ones see, cruising at half speed otherwise.
"""

from controller import Robot

TIME_STEP = 32
MAX_SPEED = 6.28
THRESHOLD = 80.0  # counts: a sensor reads about 67 with nothing within 7 cm

robot = Robot()
sensors = []
for i in range(8):
    sensor = robot.getDevice(f"ps{i}")
    sensor.enable(TIME_STEP)
    sensors.append(sensor)

left_motor = robot.getDevice("left wheel motor")
right_motor = robot.getDevice("right wheel motor")
left_motor.setPosition(float("inf"))
right_motor.setPosition(float("inf"))
left_motor.setVelocity(0.0)
right_motor.setVelocity(0.0)

while robot.step(TIME_STEP) != -1:
    values = [s.getValue() for s in sensors]
    right_blocked = values[0] > THRESHOLD or values[1] > THRESHOLD or values[2] > THRESHOLD
    left_blocked = values[5] > THRESHOLD or values[6] > THRESHOLD or values[7] > THRESHOLD
    left_speed = right_speed = 0.5 * MAX_SPEED
    if left_blocked:
        left_speed, right_speed = 0.5 * MAX_SPEED, -0.5 * MAX_SPEED
    elif right_blocked:
        left_speed, right_speed = -0.5 * MAX_SPEED, 0.5 * MAX_SPEED
    left_motor.setVelocity(left_speed)
    right_motor.setVelocity(right_speed)
