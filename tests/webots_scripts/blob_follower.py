# A camera blob follower: the robot turns towards the red pixels of its camera image and
# drives at them; with none in view it turns on the spot, looking for some.
from controller import Robot

TIME_STEP = 32

robot = Robot()
camera = robot.getDevice("camera")
camera.enable(TIME_STEP)
width, height = camera.getWidth(), camera.getHeight()
left = robot.getDevice("left wheel motor")
right = robot.getDevice("right wheel motor")
left.setPosition(float("inf"))
right.setPosition(float("inf"))

while robot.step(TIME_STEP) != -1:
    image = camera.getImage()
    red_columns = []
    y = height // 2  # the horizon row: whatever stands on the floor crosses it
    for x in range(width):
        r = camera.imageGetRed(image, width, x, y)
        g = camera.imageGetGreen(image, width, x, y)
        b = camera.imageGetBlue(image, width, x, y)
        if r > 180 and g < 100 and b < 100:
            red_columns.append(x)
    if red_columns:
        offset = (sum(red_columns) / len(red_columns)) / (width - 1) - 0.5  # -0.5 left .. 0.5 right
        left.setVelocity(3.0 + 6.0 * offset)
        right.setVelocity(3.0 - 6.0 * offset)
    else:
        left.setVelocity(-1.5)
        right.setVelocity(1.5)
