"""A controller declares what it needs (``ControllerSpec.needs``): a run without it switches
to it and says so, a run against it is refused in one line naming the setting to add."""

from __future__ import annotations

import dataclasses
import json

import pytest

from epuck_swarm import registry
from epuck_swarm.cli import main
from epuck_swarm.config import engine_with
from epuck_swarm.design import parse_design
from epuck_swarm.errors import ConfigError
from epuck_swarm.plan import resolve
from epuck_swarm.registry import ControllerSpec, Need
from epuck_swarm.runspec import RunSpec
from epuck_swarm.trial import Trial

AVOIDER = {"algorithm": "braitenberg", "size": 30, "steps": 300}


def test_braitenberg_declares_raw_infrared_counts():
    (need,) = registry.get("braitenberg").needs
    assert (need.setting, need.value) == ("sensors.model", "epuck")
    assert need.flag == "--param sensors.model=epuck"


def test_a_run_without_the_setting_switches_to_it_and_says_so():
    plan = resolve(RunSpec(**AVOIDER), 0)
    assert plan.engine.sensors.model == "epuck" and plan.record()["sensors"]["model"] == "epuck"
    assert plan.notes == (
        "braitenberg reads raw infrared counts: running with sensors.model = epuck",
    )
    explicit = resolve(RunSpec(**AVOIDER, params={"sensors": {"model": "epuck"}}), 0)
    assert explicit.notes == () and explicit.engine == plan.engine


@pytest.mark.slow
def test_the_switch_is_what_makes_the_avoider_work():
    plan = resolve(RunSpec(**AVOIDER), 0)
    switched = Trial.build(plan).run().motion["stuck_share"]
    blind = Trial.build(dataclasses.replace(plan, engine=engine_with({}))).run()
    assert switched < 0.3 < 0.9 < blind.motion["stuck_share"]  # 0.166 and 0.967


def test_a_run_against_the_setting_is_refused_naming_what_to_add(capsys):
    with pytest.raises(ConfigError) as e:
        resolve(RunSpec(**AVOIDER, params={"sensors": {"model": "source"}}), 0)
    assert e.value.field == "sensors.model" and "--param sensors.model=epuck" in e.value.allowed
    argv = ["run", "--algorithm", "braitenberg", "--size", "30", "--steps", "300"]
    assert main([*argv, "--param", "sensors.model=source", "--quiet"]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith("epuck-swarm: error: sensors.model: 'source'")
    assert "add --param sensors.model=epuck" in line


def test_parameters_that_do_without_keep_the_setting():
    params = {"sensors": {"model": "source"}, "braitenberg": {"ambient": 0, "full_scale": 1}}
    plan = resolve(RunSpec(**AVOIDER, params=params), 0)
    assert plan.engine.sensors.model == "source" and plan.notes == ()


def test_the_command_line_states_the_switch_on_stderr(capsys):
    argv = ["run", "--algorithm", "braitenberg", "--size", "12", "--steps", "2", "--json"]
    assert main(argv) == 0
    captured = capsys.readouterr()
    assert "note: braitenberg reads raw infrared counts" in captured.err
    assert json.loads(captured.out)["config"]["sensors"]["model"] == "epuck"


def test_a_design_notes_the_switch_once_and_refuses_a_level_against_it():
    design = parse_design(
        {"runs": 2, "steps": 2, "factors": {"algorithm": ["naive", "braitenberg"]}}
    )
    assert design.notes() == [
        "braitenberg reads raw infrared counts: running with sensors.model = epuck"
    ]
    crossed = parse_design(
        {
            "runs": 1,
            "steps": 2,
            "factors": {
                "algorithm": ["braitenberg"],
                "param.sensors.model": ["source", "epuck"],
            },
        }
    )
    with pytest.raises(ConfigError) as e:
        crossed.notes()
    assert e.value.field == "factors.param.sensors.model" and e.value.value == "source"


def test_a_need_names_an_engine_setting():
    with pytest.raises(TypeError, match="needs names"):
        ControllerSpec(
            "bad",
            registry.get("naive").params_type,
            registry.get("naive").build_swarm,
            needs=(Need("model", "epuck", "counts"),),
        )
