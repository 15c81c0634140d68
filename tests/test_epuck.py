"""The real e-puck: its sensor preset, wheel control, raw counts and the Braitenberg example."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from epuck_swarm.controllers.braitenberg import Braitenberg, BraitenbergParams

from epuck_swarm.backends.continuous import ContinuousBackend
from epuck_swarm.backends.grid import GridBackend
from epuck_swarm.backends.infrared import InfraredResponse
from epuck_swarm.cli import main
from epuck_swarm.config import (
    EPUCK_IR_TABLE,
    EPUCK_RING,
    Engine,
    Sensors,
    engine_with,
    epuck_camera_range,
)
from epuck_swarm.contract import PROXIMITY_BEARINGS, STOP, Action, Kind, wheels
from epuck_swarm.errors import ConfigError
from epuck_swarm.runspec import RunSpec
from epuck_swarm.testing import perceive
from tests.helpers import hand_world, place

EPUCK = {"sensors": {"model": "epuck"}}


def robots(n: int, size: int = 30, items=None, params=EPUCK) -> ContinuousBackend:
    return ContinuousBackend(hand_world(size, items), engine_with(params), n, seed=5)


# ----------------------------------------------------------------------------- the preset
def test_the_epuck_preset_sets_every_sense_and_overrides_swap_one_back():
    s = engine_with(EPUCK).sensors
    assert (s.model, s.ring, s.response) == ("epuck", "epuck", "ir")
    assert s.proximity_range == pytest.approx(0.07 / 0.07)  # the table ends at 7 cm
    assert s.camera_fov == 0.84 and s.camera_rays == 52
    assert s.camera_range == pytest.approx(0.5 / (3 * 0.84 / 52)) == epuck_camera_range()
    assert s.comm_radius == pytest.approx(0.8 / 0.07)
    assert s.bearings == EPUCK_RING
    assert [round(math.degrees(b)) for b in EPUCK_RING] == [17, 50, 90, 150, 210, 270, 310, 343]
    back = engine_with({"sensors": {"model": "epuck", "comm_radius": 5.0}}).sensors
    assert back.comm_radius == 5.0 and back.ring == "epuck"  # only the one sense swapped
    assert Engine().sensors == Sensors.preset("source") and Sensors().bearings == PROXIMITY_BEARINGS


def test_the_preset_clips_the_avoidance_depth_to_the_sensors_reach():
    assert Engine().avoid_depth == 5.0
    assert engine_with(EPUCK).avoid_depth == 1.0


@pytest.mark.parametrize(
    ("params", "field"),
    [
        ({"sensors": {"model": "real"}}, "sensors.model"),
        ({"sensors": {"ring": "hexagonal"}}, "sensors.ring"),
        ({"sensors": {"response": "ir"}}, "sensors.proximity_range"),  # the table ends at 1 cell
        ({"sensors": {"model": 1}}, "sensors.model"),
    ],
)
def test_bad_sensor_presets_name_the_field(params, field):
    with pytest.raises(ConfigError, match=rf"^{field}: "):
        RunSpec(params=params)


@pytest.mark.parametrize(
    ("param", "field"),
    [
        ("sensors.model=epuck", "sensors.model"),
        ("sensors.ring=epuck", "sensors.ring"),
    ],
)
def test_the_grid_refuses_the_real_senses_in_one_line(param, field, capsys):
    code = main(["run", "--backend", "grid", "--steps", "2", "--size", "12", "--param", param])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1
    assert f"{field}: " in err[0] and "grid backend" in err[0] and "--backend continuous" in err[0]


def test_a_grid_scenario_with_the_epuck_preset_runs_on_the_body_and_says_so(tmp_path, capsys):
    scenario = tmp_path / "s.toml"
    scenario.write_text('backend = "grid"\nsize = 12\nsteps = 5\nswarm_density = 0.3\n')
    code = main(["run", str(scenario), "--param", "sensors.model=epuck", "--json"])
    out = capsys.readouterr()
    assert code == 0
    result = json.loads(out.out)
    assert result["backend"] == "continuous"
    assert result["config"]["sensors"]["model"] == "epuck"
    assert "sensors.model = epuck: running on the continuous backend" in out.err


# ------------------------------------------------------------------ the infrared response
def test_the_infrared_curve_is_the_table_and_its_calibration_inverts_it():
    ir = InfraredResponse(0.07)
    d, c, _ = np.asarray(EPUCK_IR_TABLE).T
    assert ir.counts(d) == pytest.approx(c)
    gaps = np.linspace(0.0, 0.07, 29)
    assert ir.gap(ir.counts(gaps)) == pytest.approx(gaps, abs=1e-12)
    assert ir.counts(np.array([0.2]))[0] == c[-1]  # beyond the table: the ambient count


def test_the_infrared_noise_has_the_tables_relative_size():
    ir = InfraredResponse(0.07)
    rng = np.random.default_rng(7)
    for d, count, sd in EPUCK_IR_TABLE[3:]:
        draws = ir.counts(np.full(20_000, d), rng.standard_normal(20_000))
        assert draws.mean() == pytest.approx(count, rel=0.002)
        assert draws.std() / count == pytest.approx(sd, rel=0.05)


def test_a_sensor_reads_counts_and_a_calibrated_k():
    b = robots(1, size=12)
    place(b, 0, 10.5, 6.0, 0.0)  # 1.5 cells from the east wall, sensor 0 at 17 degrees
    p = b.sense()[0]
    assert p.proximity_bearings == EPUCK_RING
    gap = (1.5 / math.cos(math.radians(17)) - b.radius) * b.cell  # metres to the wall
    assert gap > 0.07  # out of the infrared's reach: ambient
    assert p.proximity_raw[0] == pytest.approx(67.19, rel=0.25)
    place(b, 0, 11.0, 6.0, 0.0)
    p = b.sense()[0]
    gap = (1.0 / math.cos(math.radians(17)) - b.radius) * b.cell
    mean = float(np.interp(gap, *np.asarray(EPUCK_IR_TABLE)[:, :2].T))
    assert p.proximity_raw[0] == pytest.approx(mean, rel=0.15)
    assert p.proximity[0] == pytest.approx(1.0 - gap / 0.07, abs=0.1)
    assert p.proximity_kinds[0] == Kind.WALL
    behind = p.proximity_raw[4]  # 210 degrees: 11 cells of open floor
    assert behind < 100 and p.proximity[4] < 0.2


def test_the_forward_camera_sees_ahead_to_its_range_and_nothing_behind():
    items = {(22, 15): Kind.P, (8, 15): Kind.NP}
    b = robots(1, items=items)
    place(b, 0, 15.5, 15.5, 0.0)  # the P item 7 cells ahead, the NP item 7 behind
    kinds = [d.kind for d in b.sense()[0].camera]
    assert kinds == [Kind.P]
    source = robots(1, items=items, params={})
    assert [d.kind for d in source.sense()[0].camera] == []  # beyond the source's 5 cells


def test_range_and_bearing_messages_reach_eight_tenths_of_a_metre():
    b = robots(2)
    place(b, 0, 5.5, 15.5, 0.0)
    place(b, 1, 16.0, 15.5, 0.0)  # 10.5 cells = 0.735 m apart
    b.sense()
    b.step([Action(heading=None, broadcast="hello"), STOP])
    heard = b.sense()[1].messages
    assert [m.payload for m in heard] == ["hello"]
    assert heard[0].distance == pytest.approx(10.5, abs=0.01)


# ------------------------------------------------------------------- wheel-level control
def _circle(left: float, right: float) -> tuple[float, float]:
    """Radius of the path (m) fitted over one full circle at constant wheel speeds, and the
    analytic differential-drive radius."""
    b = robots(1, size=40)
    place(b, 0, 20.5, 20.5, 0.0)
    axle, rw = b.engine.body.axle, b.engine.body.wheel_radius
    w = rw * (right - left) / axle
    steps = math.ceil(2 * math.pi / abs(w) / b.step_seconds) + 1
    xy = []
    for _ in range(steps):
        b.sense()
        b.step([wheels(left, right)])
        xy.append(b.poses()[0, :2] * b.cell)
    xy = np.array(xy[2:])  # past the first step's acceleration
    a = np.column_stack([2 * xy, np.ones(len(xy))])
    cx, cy, c = np.linalg.lstsq(a, (xy**2).sum(axis=1), rcond=None)[0]
    return math.sqrt(c + cx * cx + cy * cy), axle / 2 * (right + left) / (right - left)


@pytest.mark.parametrize(("left", "right"), [(2.0, 4.0), (3.0, 1.0), (-1.0, 3.0), (4.0, 5.0)])
def test_constant_wheel_speeds_drive_the_analytic_arc(left, right):
    fitted, analytic = _circle(left, right)
    assert fitted == pytest.approx(abs(analytic), rel=0.02)


def test_wheel_speeds_are_clipped_at_the_motor_limit():
    b = robots(1, size=60)
    place(b, 0, 5.5, 30.5, 0.0)
    for _ in range(2):
        b.sense()
        b.step([wheels(20.0, 20.0)])
    x0 = b.poses()[0, 0]
    for _ in range(5):
        b.sense()
        b.step([wheels(20.0, 20.0)])
    speed = (b.poses()[0, 0] - x0) * b.cell / (5 * b.step_seconds)
    body = b.engine.body
    assert body.max_wheel_speed / body.wheel_radius == pytest.approx(6.29, abs=0.01)
    assert speed == pytest.approx(body.max_wheel_speed, rel=0.02)


def test_the_grid_refuses_wheel_actions_and_wheel_controllers():
    g = GridBackend(hand_world(12), Engine(), 1, seed=1)
    g.sense()
    with pytest.raises(ValueError, match="continuous backend"):
        g.step([wheels(1.0, 1.0)])
    with pytest.raises(ConfigError, match=r"^--backend: 'grid' .*continuous"):
        RunSpec(algorithm="braitenberg", backend="grid")


# ------------------------------------------------------------------- the Braitenberg example
def _counts(**at: float) -> tuple[float, ...]:
    """Raw counts: ambient everywhere but at the named sensors (s0 ... s7)."""
    raw = [67.0] * 8
    for name, value in at.items():
        raw[int(name[1:])] = value
    return tuple(raw)


def _speeds(raw: tuple[float, ...]) -> tuple[float, float]:
    p = perceive()._replace(proximity_raw=raw, proximity_bearings=EPUCK_RING)
    return Braitenberg(BraitenbergParams(), Kind.NP).wheel_speeds(p)


def test_braitenberg_cruises_straight_with_nothing_in_sight():
    assert _speeds(_counts()) == (4.88, 4.88)


def test_braitenberg_turns_away_from_the_nearer_side():
    left, right = _speeds(_counts(s1=1500.0))  # 50 degrees left: turn right
    assert left > right
    left, right = _speeds(_counts(s6=1500.0))  # 50 degrees right: turn left
    assert right > left
    near, far = _speeds(_counts(s1=3000.0)), _speeds(_counts(s1=300.0))
    assert near[0] - near[1] > far[0] - far[1] > 0  # the nearer, the harder


def test_braitenberg_turns_from_a_head_on_obstacle_and_slows():
    left, right = _speeds(_counts(s0=2000.0, s7=2000.0))
    assert left > right and (left + right) / 2 < 4.88


def test_braitenberg_parameters_refuse_bad_values():
    with pytest.raises(ConfigError, match="braitenberg.full_scale"):
        RunSpec(algorithm="braitenberg", params={"braitenberg": {"full_scale": 50.0}})


def test_a_braitenberg_robot_turns_back_from_a_wall_on_the_body():
    b = robots(1, size=20, params={"sensors": {"model": "epuck"}})
    place(b, 0, 17.5, 10.5, 0.0)  # 2.5 cells from the east wall, facing it
    robot = Braitenberg(BraitenbergParams(), Kind.NP)
    closest = math.inf
    for _ in range(15):
        b.step([robot.act(b.sense()[0])])
        x, _, heading = b.poses()[0]
        closest = min(closest, 20.0 - x - b.radius)
        if math.cos(heading) < 0:  # turned back
            break
    assert math.cos(heading) < 0 and x > 15.0  # turned back before it left the wall's side
    assert 0.0 < closest < 1.0  # it came within the infrared's reach, then turned


def test_the_real_epuck_study_pairs_every_variant_on_the_same_seeds():
    from epuck_swarm.analysis.real_epuck import VARIANTS, designs

    seeds: dict[str, set[tuple[str, int]]] = {}
    models = {}
    for study, variant, design in designs():
        runs = list(design.runs_of())
        seeds.setdefault(study, set()).add(tuple((r.config.spec().algorithm, r.seed) for r in runs))
        models[(study, variant)] = runs[0].config.spec().engine().sensors
    assert all(len(s) == 1 for s in seeds.values())  # every variant: the same seeds
    assert models[("scenario_b", "source")] == engine_with({}).sensors
    assert models[("scenario_b", "epuck")] == engine_with(EPUCK).sensors
    back = models[("scenario_b", "epuck, source comm range")]
    assert back.comm_radius == 5.0 and back.ring == "epuck"
    assert {v for s, v in models if s == "scenario_b"} == set(VARIANTS)
