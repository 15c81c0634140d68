"""The one validation layer: every field of every section refuses a wrong type on one line.

Scenario files, designs, tuning spaces and code give typed values; only ``--param`` text is
read from strings. A bool where a number belongs, NaN, a string, a list, or a value out of
range is a one-line ConfigError naming ``section.field`` (exit code 2 from the CLI).
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import typing
from dataclasses import dataclass
from typing import Annotated

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from epuck_swarm import registry
from epuck_swarm.cli import main
from epuck_swarm.config import ENGINE_SECTIONS, Body, Engine, GridOptions, Physics, Sensors
from epuck_swarm.design import parse_design
from epuck_swarm.errors import ConfigError
from epuck_swarm.faults import Faults
from epuck_swarm.runspec import RunSpec, params_from_text
from epuck_swarm.tuning.study import parse_study
from epuck_swarm.validation import above, at_least, between, check, one_of

#: The flags that keep a run that should have been refused short.
SHORT = ["--json", "--quiet", "--steps", "5", "--size", "10", "--backend", "grid"]


def _sections() -> list[tuple[str, type]]:
    """Every parameter section a scenario file may set, with its dataclass."""
    engine = Engine()
    out = [(s, type(getattr(engine, s))) for s in ENGINE_SECTIONS] + [("faults", Faults)]
    return out + [(name, registry.get(name).params_type) for name in registry.names()]


def _fields() -> list[tuple[str, str, type]]:
    """(section, field, kind) of every field of every section."""
    out = []
    for section, cls in _sections():
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            out.append((section, f.name, hints[f.name]))
    return out


FIELDS = _fields()

#: Wrong values by what they are; a field is not given the values of its own kind.
TEXT = st.one_of(
    st.sampled_from(["7", "0.5", "1", "0", "true", "nan", "", "any", "P"]),
    st.text(alphabet="abcxyz019.-_ ", max_size=6),
)
WRONG = {
    "bool": st.booleans(),
    "str": TEXT,
    "nan": st.sampled_from([math.nan, math.inf, -math.inf]),
    "list": st.lists(st.integers(0, 3), max_size=2),
    "int": st.integers(-3, 3),
    "float": st.floats(-1e6, 1e6).filter(lambda x: x != int(x)),
}


#: The categories of values that are the right type for a field of each kind.
RIGHT = {bool: {"bool"}, int: {"int"}, float: {"int", "float"}, str: set()}


#: (section, field, kind, the categories of values wrong for it), for every field.
CASES = [(s, n, k, tuple(c for c in WRONG if c not in RIGHT[k])) for s, n, k in FIELDS]


def _toml(v: object) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float) and not math.isfinite(v):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
    if isinstance(v, list):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    if isinstance(v, str):
        return json.dumps(v)
    return repr(v)


def _backend(section: str) -> str:
    """The grid (fast), unless the section's controller runs on the continuous body only."""
    algorithm = section if section in registry.names() else "naive"
    return "grid" if registry.get(algorithm).runs_on("grid") else "continuous"


def _short(section: str) -> list[str]:
    return [*SHORT[:-1], _backend(section)]


def _scenario(section: str, name: str, value: object) -> str:
    algorithm = section if section in registry.names() else "naive"
    backend = _backend(section)
    return (
        f'algorithm = "{algorithm}"\nbackend = "{backend}"\nsize = 10\nsteps = 5\n\n'
        f"[params.{section}]\n{name} = {_toml(value)}\n"
    )


def cli_error(argv: list[str], capsys) -> str:
    """Run the CLI expecting a refusal: exit 2 and exactly one line on stderr; that line."""
    capsys.readouterr()  # hypothesis reuses the fixture: drop the earlier examples' output
    try:
        code = main(argv)
    except SystemExit as e:  # argparse
        code = e.code
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert code == 2 and len(lines) == 1 and "Traceback" not in err, (code, err)
    return lines[0]


@pytest.fixture(scope="module")
def scenario_path(tmp_path_factory):
    return tmp_path_factory.mktemp("validation") / "wrong.toml"


def test_every_section_and_kind_is_covered():
    assert {s for s, _, _, _ in CASES} == {s for s, _ in _sections()}
    assert {"physics", "faults", "naive", "desert_ant", "honey_bee"} <= {s for s, *_ in CASES}
    assert {k for _, _, k, _ in CASES} == {bool, int, float, str}
    wrong = {(s, n): c for s, n, _, c in CASES}
    assert wrong["physics", "ticks_per_step"] == ("bool", "str", "nan", "list", "float")
    assert wrong["grid", "swap"] == ("str", "nan", "list", "int", "float")
    assert wrong["body", "radius"] == ("bool", "str", "nan", "list")
    assert len(CASES) > 80


@pytest.mark.parametrize(
    ("section", "name", "kind", "wrong"), CASES, ids=[f"{s}.{n}" for s, n, _, _ in CASES]
)
@settings(
    max_examples=2,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(data=st.data())
def test_a_wrong_type_in_a_scenario_file_is_one_line_and_exit_2(
    section, name, kind, wrong, data, scenario_path, capsys
):
    for what in wrong:  # one value of each wrong kind per example
        value = data.draw(WRONG[what], label=what)
        if kind is str and what == "str":
            value = f"no such {value}"  # a string, but no choice (none has a space)
        scenario_path.write_text(_scenario(section, name, value))
        line = cli_error(["run", str(scenario_path), *_short(section)], capsys)
        assert f"[params.{section}] {name}:" in line and "allowed" in line, (value, line)


def test_a_bool_ticks_per_step_in_a_scenario_file_is_refused(tmp_path, capsys):
    path = tmp_path / "bool.toml"
    path.write_text(_scenario("physics", "ticks_per_step", True))
    line = cli_error(["run", str(path), *SHORT], capsys)
    assert line.startswith(
        "epuck-swarm: error: bool.toml: [params.physics] ticks_per_step: True is not allowed"
    )
    assert "an integer in [1, 1000]" in line


@pytest.mark.parametrize(
    ("build", "field"),
    [
        (lambda: Body(radius=True), "body.radius"),
        (lambda: Sensors(camera_rays=True), "sensors.camera_rays"),
        (lambda: Physics(ticks_per_step=True), "physics.ticks_per_step"),
        (lambda: Physics(cruise_speed=math.nan), "physics.cruise_speed"),
        (lambda: Physics(step_cells=math.inf), "physics.step_cells"),
        (lambda: Body(mass=10**400), "body.mass"),  # no float holds it
        (lambda: GridOptions(swap=1), "grid.swap"),
        (lambda: Faults(destroy_step=True), "faults.destroy_step"),
        (lambda: RunSpec(size=True), "--size"),
        (lambda: RunSpec(density=True), "--density"),
        (lambda: RunSpec(world=5), "--world"),
    ],
)
def test_a_dataclass_built_in_code_refuses_a_wrong_type(build, field):
    with pytest.raises(ConfigError) as e:
        build()
    assert e.value.field == field and "\n" not in str(e.value)


def test_a_string_is_read_as_a_number_only_from_param_text(tmp_path, capsys):
    path = tmp_path / "text.toml"
    path.write_text(_scenario("physics", "ticks_per_step", "7"))
    assert "[params.physics] ticks_per_step: '7'" in cli_error(["run", str(path), *SHORT], capsys)
    params = params_from_text(["physics.ticks_per_step=7", "grid.swap=no", "naive.t_load=3"])
    assert params == {
        "physics": {"ticks_per_step": 7},
        "grid": {"swap": False},
        "naive": {"t_load": 3},
    }
    assert RunSpec(params=params).engine().physics.ticks_per_step == 7
    for flag, allowed in [
        ("physics.ticks_per_step=true", "an integer in [1, 1000]"),
        ("grid.swap=sometimes", "a bool"),
        ("honey_bee.alpha=lots", "a number in [0, 1]"),
    ]:
        with pytest.raises(ConfigError, match=rf"{flag.split('=')[0]}: .*{re.escape(allowed)}"):
            params_from_text([flag])


def test_designs_and_tuning_spaces_refuse_the_same_values():
    design = parse_design(
        {"runs": 1, "steps": 5, "factors": {"param.physics.ticks_per_step": [True]}}
    )
    with pytest.raises(ConfigError, match="factors.param.physics.ticks_per_step"):
        design.check()
    base = {"algorithm": "naive", "backend": "grid", "size": 10, "steps": 20, "record_every": 10}
    base |= {"seeds": [1]}
    search = {"tau": {"type": "float", "low": 0.0, "high": 1.0}}
    with pytest.raises(ConfigError, match=re.escape("[params.physics] ticks_per_step")):
        parse_study({**base, "params": {"physics": {"ticks_per_step": True}}, "search": search})
    ranged = {"param.naive.t_load": {"type": "categorical", "choices": [True, 3]}}
    with pytest.raises(ConfigError, match=r"search.param.naive.t_load.choices\[0\]"):
        parse_study({**base, "search": ranged})


def test_another_algorithms_section_is_checked_too():
    with pytest.raises(ConfigError, match="honey_bee.t_wait"):
        RunSpec(algorithm="naive", params={"honey_bee": {"t_wait": True}})


def test_an_int_for_a_float_field_becomes_a_float():
    body = Body(radius=1)
    assert body.radius == 1.0 and type(body.radius) is float
    assert type(RunSpec(density=1).density) is float
    assert type(Physics(ticks_per_step=8).ticks_per_step) is int


def test_messages_keep_the_wording_tests_and_users_know():
    with pytest.raises(ConfigError, match=r"grid.tie_break: .*\[0, 0.001\] \(a tie-break"):
        GridOptions(tie_break=0.5)
    with pytest.raises(
        ConfigError, match=r"sensors.camera_fov: .*a number of radians in \(0, 2 pi\]"
    ):
        Sensors(camera_fov=7.0)
    assert Sensors(camera_fov=2 * math.pi + 1e-10).camera_fov > 2 * math.pi  # rounding slack
    with pytest.raises(ConfigError, match="navigation.candidates: 4 .*an odd integer >= 1"):
        RunSpec(params={"navigation": {"candidates": 4}})
    with pytest.raises(ConfigError, match="--algorithm: 'x' .*allowed: braitenberg, desert_ant, "):
        RunSpec(algorithm="x")


@dataclass(frozen=True)
class _Tiny:
    gain: Annotated[float, above(0)] = 1.5
    count: Annotated[int, at_least(1, unit="steps")] = 3
    share: Annotated[float, between(0, 1, low_open=True)] = 0.5
    mode: Annotated[str, one_of("a", "b")] = "a"
    plain: float = 0.0
    flag: bool = False
    name: str | None = None

    def __post_init__(self):
        check(self, "tiny")


@pytest.mark.parametrize(
    ("change", "allowed"),
    [
        ({"gain": 0}, "a number > 0"),
        ({"count": 0}, "a whole number of steps >= 1"),
        ({"count": 2.0}, "a whole number of steps >= 1"),
        ({"share": 0.0}, "a number in (0, 1]"),
        ({"mode": "c"}, "a, b"),
        ({"plain": math.nan}, "a finite number"),
        ({"plain": "0"}, "a finite number"),
        ({"flag": 0}, "true or false"),
        ({"name": 3}, "a string, or nothing"),
    ],
)
def test_one_declared_field_is_one_line(change, allowed):
    with pytest.raises(ConfigError) as e:
        _Tiny(**change)
    (name,) = change
    assert e.value.field == f"tiny.{name}" and e.value.allowed == allowed
    assert _Tiny(name="x").name == "x" and _Tiny().plain == 0.0
