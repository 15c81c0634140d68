# Two robots talking: every robot says its name and the time each step on channel 1, and
# keeps, in its customData, the last words it heard with their direction and strength.
from controller import Robot

TIME_STEP = 32

robot = Robot()
emitter = robot.getDevice("emitter")
receiver = robot.getDevice("receiver")
receiver.enable(TIME_STEP)
emitter.setChannel(1)
receiver.setChannel(1)
heard = 0
while robot.step(TIME_STEP) != -1:
    emitter.send(f"{robot.getName()} at {robot.getTime():.3f}")
    while receiver.getQueueLength() > 0:
        message = receiver.getString()
        x, y, z = receiver.getEmitterDirection()
        strength = receiver.getSignalStrength()
        heard += 1
        robot.setCustomData(f"{heard}|{message}|{x:.6f} {y:.6f} {z:.6f}|{strength:.6f}")
        receiver.nextPacket()
