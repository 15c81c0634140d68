"""The controller checker judges a controller by what it declares, not by guesses.

Its bad values come from each parameter's own declaration (kind, ``Annotated`` range, choices,
``| None``); a controller is failed only for accepting what it says it refuses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated

import pytest

from epuck_swarm import registry, validation
from epuck_swarm.checks import ConformanceError, check_controller
from epuck_swarm.checks.controller_checks import bad_values
from epuck_swarm.validation import above, at_least, between, check, one_of
from tests.test_plugins import forget, spinner_file  # noqa: F401  (forget: a fixture)


def test_a_valid_wheel_speed_controller_passes(tmp_path, forget):  # noqa: F811
    spec = registry.load_file(spinner_file(tmp_path))
    forget.append(spec.name)
    check_controller(spec, checks=["parameters"])  # left, right in [-6.29, 6.29]; label None
    check_controller(spec)  # every check; the grid refuses it, as it declares


def test_a_controller_that_accepts_an_out_of_range_speed_fails(tmp_path, forget):  # noqa: F811
    spec = registry.load_file(spinner_file(tmp_path, checked=False))
    forget.append(spec.name)
    with pytest.raises(ConformanceError) as e:
        check_controller(spec, checks=["parameters"])
    text = str(e.value)
    assert "'parameters' failed (spinner)" in text
    assert f"spinner.left={math.nextafter(-6.29, -math.inf)!r} was accepted" in text
    assert "declared: a number of rad/s in [-6.29, 6.29]" in text


@dataclass(frozen=True)
class Knobs:
    """Every shape of declaration the checker reads."""

    speed: Annotated[float, between(-6.29, 6.29, unit="rad/s")] = 0.0
    gain: float = 1.0  # no declared bound: checked for its kind only
    steps: Annotated[int, at_least(1, unit="steps")] = 5
    window: Annotated[int, between(1, 9, odd=True)] = 3
    rate: Annotated[float, above(0, high=1, high_open=True)] = 0.5
    mode: Annotated[str, one_of("a", "b")] = "a"
    flag: bool = False
    file: str | None = None
    limit: Annotated[float, at_least(0)] | None = None
    table: tuple[int, ...] = ()

    def __post_init__(self):
        check(self, "knobs")


def test_bad_values_come_from_the_declaration():
    fields = validation.declared(Knobs)
    below, above_ = math.nextafter(-6.29, -math.inf), math.nextafter(6.29, math.inf)
    speed = bad_values(fields["speed"])
    assert {below, -12.58, above_, 12.58} <= set(speed) and None in speed
    assert all(not fields["speed"].fits(v) for v in speed)
    assert [type(v) for v in bad_values(fields["gain"])] == [float, float, str, bool, type(None)]
    assert -1.0 not in bad_values(fields["gain"])  # a negative gain is not declared bad
    assert 0 in bad_values(fields["steps"]) and 1.5 in bad_values(fields["steps"])
    assert {0, 10, 2} <= set(bad_values(fields["window"]))  # below, above, even
    assert {0, 1} <= set(bad_values(fields["rate"]))  # open ends are refused themselves
    assert "no such choice" in bad_values(fields["mode"])
    assert "maybe" in bad_values(fields["flag"])
    assert None not in bad_values(fields["file"]) and 1 in bad_values(fields["file"])
    assert None not in bad_values(fields["limit"]) and -1.0 in bad_values(fields["limit"])
    assert bad_values(fields["table"]) == []  # a type the validation does not check
    for name, f in fields.items():
        assert not any(f.fits(v) for v in bad_values(f)), name
