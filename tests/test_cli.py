"""The run command line: output contract and one-line errors."""

import json
import subprocess
import sys

import pandas as pd
import pytest

from epuck_swarm.cli import COMMANDS, main


def run_cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "epuck_swarm", *args], capture_output=True, text=True, timeout=120
    )


@pytest.mark.parametrize(
    "args,field",
    [
        (["--density", "1.5"], "--density"),
        (["--algorithm", "foo"], "--algorithm"),
        (["--size", "0"], "--size"),
        (["--ratio", "-0.1"], "--ratio"),
        (["--backend", "quantum"], "--backend"),
        (["--param", "navigation.depth=-1"], "navigation.depth"),
        (["--param", "nonsense"], "--param"),
        (["/nonexistent/world.npz"], "SOURCE"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(args, field, capsys):
    assert main(["run", "--steps", "5", "--quiet", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert field in err and "allowed" in err


def test_corrupt_world_file_no_traceback(tmp_path):
    bad = tmp_path / "broken.world"
    bad.write_bytes(b"this is not a world")
    r = run_cli("run", str(bad), "--steps", "5")
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert "world file" in r.stderr


def test_argparse_errors_are_one_line(capsys):
    with pytest.raises(SystemExit) as e:
        main(["run", "--density", "lots"])
    assert e.value.code == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_json_output_and_parquet(tmp_path, capsys):
    out = tmp_path / "runs.parquet"
    code = main(
        [
            "run",
            "--size",
            "12",
            "--density",
            "0.2",
            "--steps",
            "60",
            "--record-every",
            "20",
            "--runs",
            "2",
            "--seed",
            "7",
            "--json",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    captured = capsys.readouterr()
    doc = json.loads(captured.out)
    for key in (
        "algorithm",
        "backend",
        "seeds",
        "E_P",
        "E_NP",
        "runs",
        "series",
        "config",
        "step_seconds",
        "wall_seconds",
    ):
        assert key in doc
    assert doc["seeds"] == [7, 8]
    assert doc["series"]["t"] == [0, 20, 40, 60]
    assert set(doc["series"]) >= {"t", "E_P", "E_NP", "tau"}
    assert doc["step_seconds"] == pytest.approx((1 + 2**0.5) / 2 * 0.07 / 0.1)
    for key in ("stuck_share", "pickups_per_robot_step", "failed_grips", "round_trip_steps"):
        assert key in doc and all(key in r for r in doc["runs"])
    assert 0 <= doc["stuck_share"] <= 1 and doc["failed_grips"] >= 0
    assert doc["config"]["navigation"]["avoid_weight"] == 0.5
    assert captured.err == ""  # no progress bar with --json
    frame = pd.read_parquet(out)
    assert len(frame) == 2 and list(frame["seed"]) == [7, 8]
    assert {
        "stuck_share",
        "pickups_per_robot_step",
        "failed_grips",
        "round_trip_steps",
        "stuck_cells",
        "stuck_counts",
    } <= set(frame.columns)
    assert list(frame["series.t"].iloc[0]) == [0, 20, 40, 60]


def test_help_states_units_and_defaults():
    r = run_cli("run", "--help")
    assert r.returncode == 0
    assert "cells" in r.stdout and "default 10000" in r.stdout and "0.845 s" in r.stdout


def test_a_crashing_trial_is_one_line_naming_seed_and_report(tmp_path, monkeypatch, capsys):
    # A controller with a bug (it raises at its third step): `run` must say which run failed
    # and where the traceback went, in one line, with exit code 1.
    from dataclasses import dataclass

    from epuck_swarm import registry
    from epuck_swarm.contract import STOP

    @dataclass(frozen=True)
    class Params:
        pass

    class Buggy:
        state, role = "explore", "forager"

        def __init__(self, kind):
            self.item_type, self.steps = kind, 0

        def act(self, p):
            self.steps += 1
            if self.steps == 3:
                raise ZeroDivisionError("a bug in the controller")
            return STOP

    monkeypatch.setitem(
        registry._REGISTRY,
        "buggy",
        registry.ControllerSpec(
            "buggy", Params, lambda prm, kinds, rngs: [Buggy(k) for k in kinds]
        ),
    )
    monkeypatch.setenv("EPUCK_SWARM_CRASH_DIR", str(tmp_path))
    code = main(
        [
            "run",
            "--algorithm",
            "buggy",
            "--backend",
            "grid",
            "--size",
            "12",
            "--steps",
            "10",
            "--seed",
            "41",
            "--quiet",
        ]
    )
    assert code == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert "seed 41" in err and "buggy on grid" in err and "ZeroDivisionError" in err
    reports = list(tmp_path.glob("crash-*.txt"))
    assert len(reports) == 1 and str(reports[0]) in err
    text = reports[0].read_text()
    assert "Traceback" in text and "a bug in the controller" in text and '"seed": 41' in text


@pytest.mark.parametrize("command", ["", *COMMANDS])
def test_every_help_page_prints(command, capsys):
    # argparse formats help text with %: a stray "%" in a help string crashes --help.
    with pytest.raises(SystemExit) as e:
        main([command, "--help"] if command else ["--help"])
    assert e.value.code == 0
    assert "usage: epuck-swarm" in capsys.readouterr().out
