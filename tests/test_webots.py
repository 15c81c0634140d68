"""Webots e-puck controllers on the continuous body: scripts written in Webots' style run.

The scripts in ``tests/webots_scripts/`` (and the foraging example, ``examples/webots``)
were written afresh against Webots' reference manual. Each runs on one robot and on 50,
and gives the same run for the same seed; the tests below hold the devices to the
manual's semantics on hand-built scenes.
"""

from __future__ import annotations

import hashlib
import math
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from epuck_swarm.contract import Kind
from epuck_swarm.runspec import RunSpec
from epuck_swarm.trial import Trial
from epuck_swarm.webots.errors import WebotsFault
from epuck_swarm.webots.params import DEFAULT_SCRIPT
from epuck_swarm.world import World, nest_layout
from tests.helpers import require

HERE = Path(__file__).parent
SCRIPTS = HERE / "webots_scripts"
FORAGER = HERE.parent / "examples" / "webots" / "forager.py"

#: Every script of the "done when" list: deprecated getters, getDevice, encoders, camera,
#: emitter/receiver, foraging.
ALL = {
    "avoid_deprecated": SCRIPTS / "avoid_deprecated.py",
    "avoid_getdevice": Path(DEFAULT_SCRIPT),
    "odometry": SCRIPTS / "odometry.py",
    "blob_follower": SCRIPTS / "blob_follower.py",
    "talk": SCRIPTS / "talk.py",
    "forager": FORAGER,
}


def spec(script: Path | str, robots: int, steps: int = 2, **params) -> RunSpec:
    """One robot in a 20-cell arena, or 50 in a 100-cell one."""
    size = 20 if robots == 1 else 100
    return RunSpec(
        algorithm="webots",
        size=size,
        density=0.2,
        swarm_density=robots / size,
        steps=steps,
        record_every=1,
        params={"webots": {"script": str(script), **params}},
    )


def outcome(trial: Trial) -> tuple:
    """Everything a run's robots did, to compare two runs exactly."""
    result = trial.run()
    links = [c.link for c in trial.controllers]
    return (
        trial.backend.poses().tobytes(),
        trial.backend.carried().tobytes(),
        tuple(link.custom_data for link in links),
        (result.E_P, result.E_NP, result.delivered_P, result.delivered_NP),
        tuple(result.series["E_P"]),
        result.measures["webots_faults"],
    )


def _check_same(script: Path, robots: int, steps: int) -> tuple:
    first = outcome(Trial.build(spec(script, robots, steps), 5))
    again = outcome(Trial.build(spec(script, robots, steps), 5))
    assert first == again
    assert first[-1] == 0, "a robot's script faulted"
    return first


@pytest.mark.parametrize("name", list(ALL))
def test_a_script_runs_on_one_robot_and_repeats_with_its_seed(name):
    _check_same(ALL[name], 1, 3)


@pytest.mark.slow
@pytest.mark.parametrize("name", list(ALL))
def test_a_script_runs_on_fifty_robots_and_repeats_with_its_seed(name):
    poses = np.frombuffer(_check_same(ALL[name], 50, 2)[0]).reshape(-1, 3)
    assert poses.shape == (50, 3)
    assert len({tuple(p) for p in poses.round(6)}) == 50


def test_another_seed_gives_another_run():
    a = outcome(Trial.build(spec(DEFAULT_SCRIPT, 1, 3), 5))
    b = outcome(Trial.build(spec(DEFAULT_SCRIPT, 1, 3), 6))
    assert a[0] != b[0]


# --------------------------------------------------------------------------- scenes
def world_with(size: int = 20, items: dict | None = None) -> World:
    """A bare arena of ``size`` with items at given cells ({(x, y): Kind})."""
    sinks, start = nest_layout(size)
    lattice = np.zeros((size, size), dtype=np.int8)
    for (x, y), kind in (items or {}).items():
        lattice[x, y] = kind
    return World(items=lattice, sinks=sinks, start_cells=start)


def scene(script, poses, items=None, steps: int = 1, size: int = 20, tau=0.5, **params) -> Trial:
    """A trial of ``script`` on robots placed at ``poses`` (cells, rad) in a bare arena."""
    if isinstance(script, str) and not script.endswith(".py"):
        raise ValueError("give a path")
    world = world_with(size, items)
    run = RunSpec(
        algorithm="webots",
        size=size,
        swarm_density=len(poses) / size,
        steps=steps,
        tau=tau,
        record_every=1,
        params={"webots": {"script": str(script), **params}},
    )
    trial = Trial.build(run, 1, world=world)
    for i, (x, y, th) in enumerate(poses):
        trial.backend.place_robot(i, x, y, th)
    return trial


def write(tmp_path: Path, body: str, name: str = "script.py") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(body))
    return path


def test_encoder_odometry_follows_the_true_motion():
    trial = scene(SCRIPTS / "odometry.py", [(10.5, 5.5, 0.3)], steps=4)
    start = trial.backend.poses()[0].copy()
    trial.run()
    end = trial.backend.poses()[0]
    x, y, th = (float(v) for v in trial.controllers[0].link.custom_data.split())
    cell = trial.world.cell_size
    c, s = math.cos(start[2]), math.sin(start[2])
    dx, dy = (end[0] - start[0]) * cell, (end[1] - start[1]) * cell
    true = (dx * c + dy * s, -dx * s + dy * c)
    travelled = math.hypot(*true)
    assert travelled > 0.1  # it drove
    assert math.hypot(x - true[0], y - true[1]) < 0.02 * travelled
    assert abs(th - (end[2] - start[2])) < 0.02


@pytest.mark.slow
def test_the_blob_follower_drives_to_a_red_item():
    trial = scene(
        SCRIPTS / "blob_follower.py", [(5.5, 5.5, 0.0)], items={(11, 8): Kind.P}, steps=20
    )
    trial.run()
    x, y, _ = trial.backend.poses()[0]
    assert math.hypot(x - 11.5, y - 8.5) < 1.0  # against the item


def test_two_robots_talk_one_basic_step_in_flight_with_direction_and_strength():
    trial = scene(SCRIPTS / "talk.py", [(5.5, 5.5, 0.0), (8.5, 9.5, 2.0)], steps=1)
    trial.run()
    cell = trial.world.cell_size
    pose = trial.backend.poses()
    for me, other in ((1, 0), (0, 1)):
        link = trial.controllers[me].link
        heard, message, direction, strength = link.custom_data.split("|")
        name, _, when = message.split()
        assert name == trial.controllers[other].link.name
        assert float(when) == pytest.approx(link.now / 1000 - 0.032, abs=1e-9)  # a step late
        dx, dy = pose[other, :2] - pose[me, :2]
        bearing = math.atan2(dy, dx) - pose[me, 2]
        ux, uy, uz = (float(v) for v in direction.split())
        assert (ux, uy, uz) == pytest.approx((math.cos(bearing), math.sin(bearing), 0), abs=0.02)
        r = math.hypot(dx, dy) * cell
        assert float(strength) == pytest.approx(1 / r**2, rel=0.05)
        # sent after each of its steps from t = 32 ms on, heard a step later: 24 in 26 ticks
        assert int(heard) == 24


def test_a_packet_reaches_only_its_channel_and_range_never_its_sender(tmp_path):
    script = write(
        tmp_path,
        """
        from controller import Robot
        robot = Robot()
        e, r = robot.getDevice("emitter"), robot.getDevice("receiver")
        r.enable(32)
        me = robot.getName()
        if me == "e-puck":
            e.setChannel(7)
        if me == "e-puck(1)":
            e.setRange(0.1)
        if me == "e-puck(2)":
            r.setChannel(7)
        got = []
        while robot.step(32) != -1:
            e.send(me)
            while r.getQueueLength():
                got.append(r.getString())
                r.nextPacket()
            robot.setCustomData(",".join(sorted(set(got))))
        """,
    )
    # robot 0 sends on 7, robot 1 reaches 0.1 m (1.4 cells), robot 2 listens on 7
    trial = scene(script, [(5.5, 5.5, 0), (7.5, 5.5, 0), (5.5, 7.5, 0), (17.5, 17.5, 0)])
    trial.run()
    heard = [c.link.custom_data for c in trial.controllers]
    assert heard[0] == "e-puck(2)"  # not itself, not 1 (out of its 0.1 m), not 3 (too far)
    assert heard[1] == "e-puck(2)"
    assert heard[2] == "e-puck"  # only channel 7
    assert heard[3] == ""  # 1.2 m away: beyond the radio's range (sensors.comm_radius, 0.8 m)


def test_the_sinks_emit_beacons_on_their_channels(tmp_path):
    script = write(
        tmp_path,
        """
        import math
        from controller import Robot
        robot = Robot()
        r = robot.getDevice("receiver")
        r.setChannel(r.CHANNEL_BROADCAST)
        r.enable(32)
        while robot.step(32) != -1:
            seen = {}
            while r.getQueueLength():
                x, y, _ = r.getEmitterDirection()
                seen[r.getString()] = (math.atan2(y, x), r.getSignalStrength())
                r.nextPacket()
            robot.setCustomData(repr(seen))
        """,
    )
    trial = scene(script, [(4.5, 10.5, -math.pi / 2)])
    trial.run()
    seen = eval(trial.controllers[0].link.custom_data)  # noqa: S307  (our own repr)
    pose = trial.backend.poses()[0]
    for kind in (Kind.P, Kind.NP):
        cx, cy = trial.world.sink(kind).centre
        bearing = math.atan2(cy - pose[1], cx - pose[0]) - pose[2]
        got, strength = seen[kind.name]
        assert math.cos(got - bearing) > 0.9999
        r = math.hypot(cx - pose[0], cy - pose[1]) * trial.world.cell_size
        assert strength == pytest.approx(1 / r**2, rel=0.02)


@pytest.mark.slow
def test_the_forager_delivers_items_home():
    items = {(10, 6): Kind.P, (9, 9): Kind.NP}
    poses = [(10.5, 3.5, math.pi / 2), (8.5, 4.5, math.pi / 2)]
    trial = scene(FORAGER, poses, items=items, steps=60)
    result = trial.run()
    assert result.delivered_P + result.delivered_NP >= 1
    assert result.measures["webots_faults"] == 0


# --------------------------------------------------------------------------- semantics
def test_a_sensor_reads_nan_until_one_period_after_enable(tmp_path):
    script = write(
        tmp_path,
        """
        from controller import Robot
        robot = Robot()
        ps = robot.getDevice("ps0")
        seen = [ps.getValue()]
        ps.enable(64)
        seen.append(ps.getValue())
        for _ in range(4):
            robot.step(32)
            seen.append(ps.getValue())
        robot.setCustomData(repr(seen))
        while robot.step(32) != -1:
            pass
        """,
    )
    trial = scene(script, [(5.5, 5.5, 0.0)])
    trial.run()
    seen = eval(trial.controllers[0].link.custom_data, {"nan": math.nan})  # noqa: S307
    assert all(math.isnan(v) for v in seen[:3])  # before enable, right after, at 32 ms
    assert 40 < seen[3] < 120  # at 64 ms: the first sample, about 67 with nothing near
    assert seen[4] == seen[3]  # 96 ms: not refreshed (period 64)
    assert seen[5] != seen[4]  # 128 ms: a new sample, another noise draw


def assert_standing(trial: Trial, stopped: list[int], moving: tuple | list = ()) -> None:
    """One more step: the stopped robots' wheels are at 0, the others still drive."""
    before = trial.backend.poses()
    trial.step()
    moved = np.hypot(*(trial.backend.poses()[:, :2] - before[:, :2]).T)
    assert (moved[stopped] < 1e-3).all()
    assert (moved[list(moving)] > 0.3).all()
    for i in stopped:
        assert trial.actions[i].wheels == (0.0, 0.0)


def test_step_rejects_a_duration_that_is_not_a_multiple_and_the_robot_stops(tmp_path, capsys):
    script = write(
        tmp_path,
        """
        from controller import Robot
        robot = Robot()
        m = robot.getDevice("left wheel motor")
        m.setPosition(float("inf"))
        m.setVelocity(4.0)
        robot.step(32)
        robot.step(40)
        """,
    )
    trial = scene(script, [(5.5, 5.5, 0.0), (10.5, 10.5, 0.0)])
    trial.start()
    trial.step()
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if "webots" in line]
    assert len(lines) == 2  # one per robot
    assert "e-puck: script.py:8: WebotsError: Robot.step(40)" in lines[0]
    assert [c.state for c in trial.controllers] == ["stopped", "stopped"]
    assert_standing(trial, [0, 1])


def test_a_fault_stops_its_robot_alone_and_strict_ends_the_run(tmp_path, capsys):
    script = write(
        tmp_path,
        """
        import sys
        from controller import Robot
        robot = Robot()
        left, right = robot.getDevice("left wheel motor"), robot.getDevice("right wheel motor")
        for m in (left, right):
            m.setPosition(float("inf"))
            m.setVelocity(3.0)
        n = 0
        while robot.step(32) != -1:
            n += 1
            if n == 5 and robot.getName() == "e-puck":
                {}["missing"]
            if n == 7 and robot.getName() == "e-puck(1)":
                sys.exit(3)
        """,
    )
    poses = [(5.5, 5.5, 0.0), (5.5, 10.5, 0.0), (5.5, 15.5, 0.0)]
    trial = scene(script, poses)
    trial.start()
    trial.step()
    err = capsys.readouterr().err.splitlines()
    assert err == [
        "epuck-swarm: webots: e-puck: script.py:13: KeyError: 'missing'; its robot stops, "
        "the run goes on",
        "epuck-swarm: webots: e-puck(1): script.py:15: called sys.exit(3); its robot stops, "
        "the run goes on",
    ]
    assert [c.state for c in trial.controllers] == ["stopped", "stopped", "running"]
    assert_standing(trial, [0, 1], moving=[2])
    trial.finish()
    with pytest.raises(WebotsFault, match=r"e-puck: script.py:13: KeyError"):
        scene(script, poses, strict=True).run()


def test_a_script_that_never_steps_is_stopped_after_its_wall_time(tmp_path, capsys):
    script = write(
        tmp_path,
        """
        from controller import Robot
        robot = Robot()
        while True:
            try:
                pass
            except Exception:
                pass
        """,
    )
    trial = scene(script, [(5.5, 5.5, 0.0), (9.5, 5.5, 0.0)], stall_seconds=0.2)
    trial.run()
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 2
    assert err[0].startswith("epuck-swarm: webots: e-puck: script.py")
    assert "ran 0.2 s of wall time without calling step()" in err[0]


def test_prints_are_prefixed_and_quiet_silences_them(tmp_path, capsys):
    from epuck_swarm.webots.runtime import quiet

    script = write(
        tmp_path,
        """
        from controller import Robot
        robot = Robot()
        print("hello", robot.getName())
        print("custom", robot.getCustomData(), end="")
        robot.getDevice("nonsense")
        robot.getDistanceSensor("ps0").enable(32)
        robot.getDevice("left wheel motor").setVelocity(10)
        while robot.step(32) != -1:
            pass
        """,
    )
    scene(script, [(5.5, 5.5, 0.0), (9.5, 5.5, 0.0)]).run()
    out = capsys.readouterr()
    assert out.out == ""
    lines = out.err.splitlines()
    assert "[e-puck] hello e-puck" in lines
    assert "[e-puck(1)] hello e-puck(1)" in lines
    assert any(line.startswith("[e-puck] custom ") for line in lines)  # flushed at the end
    warnings = [line for line in lines if "Warning" in line]
    assert warnings == [  # once a run, not once a robot
        "[e-puck] Warning: Robot.getDevice('nonsense'): this e-puck has no such device",
        "[e-puck] Warning: Robot.getDistanceSensor is deprecated: use Robot.getDevice",
        "[e-puck] Warning: Motor 'left wheel motor': setVelocity(10) is beyond its maxVelocity "
        "6.28; set to 6.28",
    ]
    with quiet():
        scene(script, [(5.5, 5.5, 0.0)]).run()
    assert capsys.readouterr().err == ""


def test_the_controller_module_exists_only_inside_runs(tmp_path):
    script = write(
        tmp_path,
        """
        import controller
        from controller import Robot, LED
        robot = Robot()
        LED("led3").set(1)
        robot.setCustomData(controller.__name__)
        while robot.step(32) != -1:
            pass
        robot.setCustomData("cleaned up")
        """,
    )
    assert "controller" not in sys.modules
    trial = scene(script, [(5.5, 5.5, 0.0)])
    trial.step()
    assert trial.controllers[0].link.custom_data == "epuck_swarm.webots.controller"
    assert trial.controllers[0].leds == (0, 0, 0, 1, 0, 0, 0, 0, 0, 0)
    assert "controller" not in sys.modules
    with pytest.raises(ModuleNotFoundError):
        import controller  # noqa: F401
    trial.finish()  # step() returns -1: the script's cleanup runs
    assert trial.controllers[0].link.custom_data == "cleaned up"


def test_ground_sensors_see_the_dark_sinks_and_the_imu_reads_gravity(tmp_path):
    script = write(
        tmp_path,
        """
        from controller import Robot
        robot = Robot()
        gs = [robot.getDevice(f"gs{i}") for i in range(3)]
        acc, gyro = robot.getDevice("accelerometer"), robot.getDevice("gyro")
        for d in gs + [acc, gyro]:
            d.enable(32)
        left, right = robot.getDevice("left wheel motor"), robot.getDevice("right wheel motor")
        left.setPosition(float("inf"))
        right.setPosition(float("inf"))
        left.setVelocity(-2.0)
        right.setVelocity(2.0)
        values = []
        while robot.step(32) != -1:
            values.append([g.getValue() for g in gs] + acc.getValues() + gyro.getValues())
            robot.setCustomData(repr(values[-1]))
        """,
    )
    sink = world_with().sink(Kind.P)
    on_sink = (sink.x0 + 0.5, sink.y0 + 0.5, 0.0)
    trial = scene(script, [on_sink, (10.5, 10.5, 0.0)])
    trial.run()
    home, away = (eval(c.link.custom_data) for c in trial.controllers)  # noqa: S307
    assert home[:3] == [300.0, 300.0, 300.0]  # the sinks' dark floor: the table's end
    assert away[:3] == pytest.approx([781.25] * 3)  # white floor, 5 mm below
    assert away[5] == 9.81
    turn = 2 * 2.0 * 0.0205 / 0.053  # the turn rate of wheels at -2 and 2 rad/s
    assert away[8] == pytest.approx(turn, rel=0.05)
    assert abs(away[3]) < 0.5 and abs(away[4]) < 0.5  # turning on the spot: no speed change


def test_a_motor_in_position_control_turns_its_wheel_to_the_target(tmp_path):
    script = write(
        tmp_path,
        """
        from controller import Robot
        robot = Robot()
        left = robot.getDevice("left wheel motor")
        sensor = robot.getDevice("left wheel sensor")
        sensor.enable(32)
        left.setPosition(3.0)
        while robot.step(32) != -1:
            robot.setCustomData(str(sensor.getValue()))
        """,
    )
    trial = scene(script, [(10.5, 10.5, 0.0)], steps=3)
    trial.run()
    assert float(trial.controllers[0].link.custom_data) == pytest.approx(3.0, abs=0.05)


def test_the_gripper_connector_grips_and_delivers_by_the_task_rules(tmp_path):
    script = write(
        tmp_path,
        """
        from controller import Robot
        robot = Robot()
        gripper = robot.getDevice("gripper")
        gripper.enablePresence(32)
        left, right = robot.getDevice("left wheel motor"), robot.getDevice("right wheel motor")
        left.setPosition(float("inf"))
        right.setPosition(float("inf"))
        log = []
        while robot.step(32) != -1:
            log.append((gripper.getPresence(), gripper.isLocked()))
            if gripper.getPresence() == 1 and not gripper.isLocked():
                gripper.lock()
            if gripper.isLocked():
                gripper.unlock()
            robot.setCustomData(repr(log))
        """,
    )
    sink = world_with().sink(Kind.P)
    item = {(sink.x0 + 1, 1): Kind.P}  # one cell east of the robot, beside its sink
    trial = scene(script, [(sink.x0 + 0.5, 1.5, 0.0)], items=item)
    result = trial.run()
    log = eval(trial.controllers[0].link.custom_data)  # noqa: S307
    assert log[0] == (1, False)  # sampled at 32 ms: the item in reach
    assert (1, True) in log  # gripped: present and locked
    assert result.delivered_P == 1  # unlocked at its sink: delivered
    assert log[-1] == (0, False)


def test_leds_show_in_frames(tmp_path):
    from epuck_swarm.frames.observer import scene_of
    from epuck_swarm.frames.painter import ArenaPainter
    from epuck_swarm.frames.snapshot import Snapshot
    from epuck_swarm.viz.scene import LED_COLORS
    from tests.test_frames import _color_at

    script = write(
        tmp_path,
        """
        from controller import Robot
        robot = Robot()
        robot.getDevice("led8").set(1)
        robot.getDevice("led2").set(1)
        while robot.step(32) != -1:
            pass
        """,
    )
    trial = scene(script, [(10.5, 10.5, 0.0)])
    trial.step()
    assert trial.controllers[0].leds == (0, 0, 1, 0, 0, 0, 0, 0, 1, 0)
    snap = Snapshot.of(trial)
    assert len(snap.leds) == 2
    painter = ArenaPainter(scene_of(trial), width=640)
    frame = painter.paint(snap)
    x, y, _ = trial.backend.poses()[0]
    assert _color_at(frame, painter, x, y) == LED_COLORS[8]  # the body LED, green
    assert _color_at(frame, painter, x, y - 0.42) == LED_COLORS[2]  # led2: the right side
    trial.finish()


def test_unifr_api_epuck_runs_on_the_emulation():
    """A real client: unifr-api-epuck's ``wrapper.get_robot()``, as a course's script starts."""
    for module in ("unifr_api_epuck", "torch", "torchvision", "cv2"):
        require(module)  # the wrapper imports all of them (the unifr extra)
    trial = scene(SCRIPTS / "unifr_client.py", [(5.5, 5.5, 0.0), (8.5, 5.5, math.pi)], steps=2)
    trial.run()
    for me, other in ((0, 1), (1, 0)):
        link = trial.controllers[me].link
        assert link.stopped is None and link.fault_line is None  # it ran to the run's end
        steps, heard, last, shape, speed = link.custom_data.split("|")
        # go_on steps 64 ms: 26 in 2 source steps of 26 basic steps; it ignores the run's
        # end (go_on is always True), so its loop also runs the steps after it
        assert int(steps) >= 26
        assert int(heard) >= 24 and last.startswith(trial.controllers[other].link.name)
        assert shape == "(39, 52)"
    assert trial.controllers[0].leds[:2] == (1, 100 * 256**2)  # unifr: red 0-100 as 0xRR0000


# --------------------------------------------------------------------------- the command line
def test_run_webots_json_stays_clean_and_prints_go_to_stderr(tmp_path, capsys):
    import json

    from epuck_swarm.cli import main

    script = write(
        tmp_path,
        """
        from controller import Robot
        robot = Robot()
        print("starting", robot.getName())
        while robot.step(32) != -1:
            pass
        """,
    )
    args = [
        "run",
        "--webots",
        str(script),
        "--size",
        "12",
        "--swarm-density",
        "0.2",
        "--steps",
        "1",
    ]
    assert main([*args, "--json"]) == 0
    out = capsys.readouterr()
    summary = json.loads(out.out)  # one JSON object, nothing else
    assert summary["algorithm"] == "webots"
    assert summary["config"]["webots"]["script"] == str(script.resolve())
    assert len(summary["config"]["webots"]["script_sha256"]) == 64
    assert summary["time_mapping"].startswith("continuous: one step = 26 ticks of 32 ms")
    assert "[e-puck] starting e-puck" in out.err.splitlines()
    assert main([*args, "--quiet"]) == 0
    assert capsys.readouterr().err == ""


def test_run_webots_refuses_bad_input_in_one_line(tmp_path, capsys):
    from epuck_swarm.cli import main

    script = write(tmp_path, "from controller import Robot\nRobot().step(32)\n")
    cases = [
        (["--webots", str(tmp_path / "missing.py")], "webots.script"),
        (["--webots", str(script), "--algorithm", "naive"], "--algorithm"),
        (["--webots-strict"], "--webots-strict"),
        (
            ["--webots", str(script), "--checkpoint-every", "5", "--checkpoint", str(tmp_path)],
            "--checkpoint-every",
        ),
        (
            ["--webots", str(script), "--param", "physics.ticks_per_step=7"],
            "physics.ticks_per_step",
        ),
    ]
    for extra, field in cases:
        assert main(["run", "--steps", "1", "--size", "12", *extra]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith(f"epuck-swarm: error: {field}"), err


@pytest.mark.slow
def test_leds_show_in_the_rerun_viewer(tmp_path):
    require("rerun")
    from rerun.chunk import RrdReader

    from epuck_swarm.viz import RerunSession
    from tests.test_viewer import _events

    script = write(
        tmp_path,
        """
        from controller import Robot
        robot = Robot()
        led = robot.getDevice("led0")
        n = 0
        while robot.step(32) != -1:
            n += 1
            led.set(n > 30)  # the front LED lights during the second step
        """,
    )
    path = tmp_path / "leds.rrd"
    session = RerunSession(f"save={path}")
    trial = scene(script, [(5.5, 5.5, 0.0), (12.5, 12.5, 1.0)], steps=2)
    trial.observers.append(session.observer())
    trial.run()
    store = RrdReader(path).stream().collect()
    events = _events(store, "/world/robots/leds")
    positions = dict(events["/world/robots/leds:Points2D:positions"])
    assert len(positions.get(1, [])) == 0  # step 1: all off
    lit = np.stack(list(positions[2]))
    assert lit.shape == (2, 2)  # step 2: each robot's led0, at its front
    pose = trial.backend.poses()
    front = pose[:, :2] + 0.42 * np.column_stack([np.cos(pose[:, 2]), np.sin(pose[:, 2])])
    assert np.allclose(lit, front, atol=1e-4)


def test_two_threads_cannot_run_webots_scripts_at_once():
    from epuck_swarm.errors import ConfigError
    from epuck_swarm.webots import runtime

    trial = scene(Path(DEFAULT_SCRIPT), [(5.5, 5.5, 0.0)])
    trial.step()
    runtime._RUNNING[0] = -1  # as if another thread's script were running now
    try:
        with pytest.raises(ConfigError, match="--nthreads 1"):
            trial.step()
    finally:
        runtime._RUNNING[0] = None
    trial.step()  # alone again: it goes on
    trial.finish()


@pytest.mark.slow
def test_a_design_sweeps_scripts_on_two_workers_and_rows_name_each_script(tmp_path):
    """A sweep's workers find the ``webots`` controller by name and each script by its path."""
    from epuck_swarm.design import load_design
    from epuck_swarm.results import read_results
    from epuck_swarm.sweep import run_sweep

    mine = tmp_path / "spin.py"
    mine.write_text(
        textwrap.dedent(
            """
            from controller import Robot
            robot = Robot()
            left = robot.getDevice("left wheel motor")
            left.setPosition(float("inf"))
            left.setVelocity(2.0)
            while robot.step(32) != -1:
                pass
            """
        )
    )
    design = tmp_path / "scripts.toml"
    design.write_text(
        textwrap.dedent(
            """
            runs = 2
            steps = 2
            record_every = 1
            [factors]
            algorithm = ["webots"]
            backend = ["continuous"]
            size = [12]
            "param.webots.script" = ["avoid_obstacles.py", "spin.py"]
            """
        )
    )
    summary = run_sweep(load_design(design), tmp_path / "out", workers=2)
    assert (summary.ok, summary.failed) == (4, 0)
    rows = read_results(tmp_path / "out", columns=["cfg.*", "webots_faults"])
    digest = hashlib.sha256(mine.read_bytes()).hexdigest()
    scripts = dict(zip(rows["cfg.webots.script"], rows["cfg.webots.script_sha256"], strict=True))
    assert scripts[str(mine.resolve())] == digest
    assert set(scripts) == {str(mine.resolve()), str(Path(DEFAULT_SCRIPT).resolve())}
    assert set(rows["webots_faults"]) == {0}
