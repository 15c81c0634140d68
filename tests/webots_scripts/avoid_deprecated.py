# An obstacle avoider as Webots' tutorials of before R2021a wrote it: the typed getters.
from controller import Robot

TIME_STEP = 64
MAX_SPEED = 6.28

robot = Robot()
ps = []
for name in ["ps0", "ps1", "ps2", "ps3", "ps4", "ps5", "ps6", "ps7"]:
    ps.append(robot.getDistanceSensor(name))
    ps[-1].enable(TIME_STEP)
leftMotor = robot.getMotor("left wheel motor")
rightMotor = robot.getMotor("right wheel motor")
leftMotor.setPosition(float("inf"))
rightMotor.setPosition(float("inf"))
leftMotor.setVelocity(0.0)
rightMotor.setVelocity(0.0)

while robot.step(TIME_STEP) != -1:
    psValues = [sensor.getValue() for sensor in ps]
    right_obstacle = psValues[0] > 80.0 or psValues[1] > 80.0 or psValues[2] > 80.0
    left_obstacle = psValues[5] > 80.0 or psValues[6] > 80.0 or psValues[7] > 80.0
    leftSpeed = 0.5 * MAX_SPEED
    rightSpeed = 0.5 * MAX_SPEED
    if left_obstacle:
        leftSpeed = 0.5 * MAX_SPEED
        rightSpeed = -0.5 * MAX_SPEED
    elif right_obstacle:
        leftSpeed = -0.5 * MAX_SPEED
        rightSpeed = 0.5 * MAX_SPEED
    leftMotor.setVelocity(leftSpeed)
    rightMotor.setVelocity(rightSpeed)
