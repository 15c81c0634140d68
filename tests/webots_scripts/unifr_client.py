# A teaching script written against unifr-api-epuck (its documented methods), as a course
# would write it: obstacle avoidance on the proximity sensors, LEDs, the camera, and
# messages between robots through Webots' emitter and receiver.
from unifr_api_epuck import wrapper

# With no IP address the wrapper gives the e-puck it drives through Webots' controller module.
robot = wrapper.get_robot()

robot.init_sensors()
robot.init_camera()
robot.init_webots_communication()
robot.enable_led(0)
robot.enable_led(1, 100, 0, 0)

heard = []
steps = 0
while robot.go_on():
    prox = robot.get_prox()
    if max(prox[0], prox[7]) > 100:
        robot.set_speed(-2, 2)
    else:
        robot.set_speed(3, 3)
    robot.send_msg(f"{robot.get_id()} {steps}")
    msg = robot.receive_msg()
    while msg is not None:
        heard.append(msg)
        msg = robot.receive_msg()
    red, green, blue = robot.get_camera()
    steps += 1
    robot.set_id(robot.get_id())
    report = f"{steps}|{len(heard)}|{heard[-1] if heard else ''}|{red.shape}|{robot.get_speed()}"
    robot._WebotsEpuck__robot.setCustomData(report)
