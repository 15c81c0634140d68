"""The benchmark times a real run's window and reports the floor of the continuous engine."""

import json

import pytest

from epuck_swarm.bench import Point, bench_world, run_point
from epuck_swarm.cli import main
from tests.helpers import require


def test_a_continuous_point_has_the_window_split_and_floor():
    row = run_point(Point("continuous", "honey_bee", 20, 0.3, 10, steps=3, warmup=2))
    assert row["window_steps"] == [2, 5] and row["ticks"] == 21
    assert row["floor_seconds"] > 0 and row["floor_ratio"] == pytest.approx(
        row["seconds_per_tick"] / row["floor_seconds"]
    )
    shares = [v for k, v in row.items() if k.endswith("_share")]
    assert sum(shares) == pytest.approx(1.0, abs=1e-6)
    assert row["observers_share"] > 0  # the Recorder is timed with the rest
    assert row["setup_seconds"] > 0


def test_a_grid_point_has_the_split_and_no_floor():
    row = run_point(Point("grid", "naive", 20, 0.3, 10, steps=20, warmup=2))
    assert row["floor_ratio"] is None and row["robot_steps_per_s"] > 0
    shares = {k: v for k, v in row.items() if k.endswith("_share")}
    assert {"sensing_share", "avoidance_share", "moves_share"} <= shares.keys()
    assert min(shares.values()) >= 0 and sum(shares.values()) == pytest.approx(1.0, abs=1e-6)
    assert shares["sensing_share"] > 0 and shares["controllers_share"] > 0


def test_more_robots_than_the_start_block_start_near_the_nest():
    world = bench_world(Point("grid", "naive", 20, 0.5, 60, steps=1), seed=3)
    assert len(world.start_cells) == 60
    assert not world.items[tuple(world.start_cells.T)].any()
    assert len({tuple(c) for c in world.start_cells.tolist()}) == 60


def test_bench_json_and_bad_backend(capsys):
    assert (
        main(
            [
                "bench",
                "--backend",
                "grid",
                "--size",
                "16",
                "--density",
                "0.2",
                "--robots",
                "8",
                "--ticks",
                "5",
                "--warmup",
                "1",
                "--json",
            ]
        )
        == 0
    )
    rows = json.loads(capsys.readouterr().out)
    assert rows[0]["window_steps"] == [1, 6] and "floor_ratio" in rows[0]
    assert main(["bench", "--backend", "quantum"]) == 2
    assert "--backend" in capsys.readouterr().err


@pytest.mark.slow
def test_bench_env_times_the_environment_beside_a_plain_run(capsys):
    require("pettingzoo")
    assert main(["bench", "--env", "--size", "16", "--ticks", "21", "--warmup", "2", "--json"]) == 0
    (row,) = json.loads(capsys.readouterr().out)
    assert row["agents"] == 8 and row["steps"] == 3 and row["action"] == "heading"
    assert row["env_steps_per_s"] > 0 and row["plain_steps_per_s"] > 0
    assert 0 < row["env_layer_share"] < 1 and 0 < row["plain_controllers_share"] < 1
