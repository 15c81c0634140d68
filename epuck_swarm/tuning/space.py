"""The ``[search]`` table of a study: one range per tuned key, as Optuna distributions.

A key is ``tau`` (tau(0)) or ``"param.<section>.<name>"`` (an engine, fault or controller
parameter). Each value is an inline table with a ``type``:

- ``{ type = "int", low = 2, high = 30 }`` (optional ``step``, or ``log = true``),
- ``{ type = "float", low = 0.0, high = 1.0 }`` (optional ``step``, or ``log = true``),
- ``{ type = "log", low = 0.01, high = 1.0 }`` (a float range sampled on a log scale),
- ``{ type = "categorical", choices = ["unemployed", "scout"] }``.

The ranges are checked by the study (:mod:`epuck_swarm.tuning.study`), which builds the
trial's configuration at both ends of each range, so a value the parameter's dataclass
refuses fails before any run, with the dataclass's own message.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..errors import ConfigError
from ..validation import is_integer, is_number

KINDS = ("int", "float", "log", "categorical")
#: Integer ranges of at most this many inner values are checked at every value.
CHECK_ALL = 256

#: The keys a range of each type may have besides ``type``.
_KEYS = {
    "int": ("low", "high", "step", "log"),
    "float": ("low", "high", "step", "log"),
    "log": ("low", "high"),
    "categorical": ("choices",),
}


@dataclass(frozen=True)
class Dimension:
    """One tuned key and its range.

    Attributes:
        key: ``tau`` or ``param.<section>.<name>``; also the Optuna parameter name.
        kind: int, float or categorical (a ``log`` range is a float with ``log`` set).
        low: the smallest value (int and float).
        high: the largest value, included.
        log: sample on a log scale (needs low > 0).
        step: the grid step (int and float), or None.
        choices: the values of a categorical key.
    """

    key: str
    kind: str
    low: Any = None
    high: Any = None
    log: bool = False
    step: Any = None
    choices: tuple[Any, ...] = ()

    def ends(self) -> tuple[tuple[str, Any], ...]:
        """The values to check, by what they are called in the study file.

        Both ends of a range and every choice; for an integer range of at most
        :data:`CHECK_ALL` values every value too, so a parameter that refuses some values
        inside its range (an odd count, say) fails here rather than in a run.
        """
        if self.kind == "categorical":
            return tuple((f"choices[{i}]", c) for i, c in enumerate(self.choices))
        out = [("low", self.low), ("high", self.high)]
        if self.kind == "int" and not self.log:
            inner = range(self.low + (self.step or 1), self.high, self.step or 1)
            if len(inner) <= CHECK_ALL:
                out += [("value", v) for v in inner]
        elif self.kind == "int" and self.high - self.low <= CHECK_ALL:
            out += [("value", v) for v in range(self.low + 1, self.high)]
        return tuple(out)

    def distribution(self) -> Any:
        """The Optuna distribution (optuna imported only here)."""
        from optuna.distributions import (
            CategoricalDistribution,
            FloatDistribution,
            IntDistribution,
        )

        if self.kind == "int":
            return IntDistribution(self.low, self.high, log=self.log, step=self.step or 1)
        if self.kind == "float":
            return FloatDistribution(self.low, self.high, log=self.log, step=self.step)
        return CategoricalDistribution(self.choices)

    def contains(self, value: Any) -> tuple[bool, Any]:
        """Whether ``value`` (a default) lies in the range, and its value as Optuna holds it."""
        if self.kind == "categorical":
            return value in self.choices, value
        if not is_number(value) or not self.low <= value <= self.high:
            return False, value
        if self.kind == "int":
            if value != int(value):
                return False, value
            value = int(value)
        if self.step is not None:
            k = (value - self.low) / self.step
            if abs(k - round(k)) > 1e-9:
                return False, value
        return True, value

    def describe(self) -> str:
        """The range in one short phrase (for the outputs)."""
        if self.kind == "categorical":
            return "one of " + ", ".join(map(str, self.choices))
        scale = ", log" if self.log else ""
        step = f", step {self.step}" if self.step is not None else ""
        return f"{self.kind} in [{self.low}, {self.high}]{step}{scale}"


def parse_dimension(key: str, table: object, field: str) -> Dimension:
    """One ``[search]`` entry; every malformed or empty range is a one-line ConfigError.

    Args:
        key: the entry's key.
        table: its value.
        field: how to name it in errors (``study.toml: search.tau``).
    """
    if not isinstance(table, dict) or table.get("type") not in KINDS:
        raise ConfigError(
            field,
            table,
            "a table with type = "
            + " | ".join(f'"{k}"' for k in KINDS)
            + ', e.g. { type = "float", low = 0.0, high = 1.0 }',
        )
    kind = table["type"]
    for k in table:
        if k != "type" and k not in _KEYS[kind]:
            raise ConfigError(
                f"{field}.{k}", table[k], f"a key of a {kind} range: " + ", ".join(_KEYS[kind])
            )
    if kind == "categorical":
        choices = table.get("choices")
        if not isinstance(choices, list) or not choices:
            raise ConfigError(f"{field}.choices", choices, "a non-empty list of values")
        if not all(isinstance(c, str | bool | int | float) for c in choices):
            raise ConfigError(f"{field}.choices", choices, "strings, numbers or booleans")
        if len(set(map(repr, choices))) != len(choices):
            raise ConfigError(f"{field}.choices", choices, "a list without repeated values")
        return Dimension(key, "categorical", choices=tuple(choices))
    log = kind == "log" or bool(table.get("log", False))
    if not isinstance(table.get("log", False), bool):
        raise ConfigError(f"{field}.log", table["log"], "true or false")
    kind = "float" if kind == "log" else kind
    bounds: dict[str, float] = {}
    for end in ("low", "high"):
        v = table.get(end)
        if kind == "int":
            if not is_integer(v):
                raise ConfigError(f"{field}.{end}", "missing" if v is None else v, "an integer")
            bounds[end] = v
        else:
            if not is_number(v):
                raise ConfigError(
                    f"{field}.{end}", "missing" if v is None else v, "a finite number"
                )
            bounds[end] = float(v)
    low, high = bounds["low"], bounds["high"]
    if not low < high:
        raise ConfigError(
            field,
            f"[{low}, {high}]",
            "a range with low < high (a value that "
            "is not tuned belongs in the study's run keys or [params])",
        )
    if log and low <= 0:
        raise ConfigError(f"{field}.low", low, "a number > 0 (a log range)")
    step = table.get("step")
    if step is not None:
        if log:
            raise ConfigError(f"{field}.step", step, "nothing on a log range")
        ok = is_integer(step) if kind == "int" else is_number(step)
        if not ok or step <= 0:
            raise ConfigError(f"{field}.step", step, f"a positive {kind}")
        k = (high - low) / step
        if abs(k - round(k)) > 1e-9:
            raise ConfigError(
                f"{field}.step", step, f"a step that divides high - low ({high - low})"
            )
        step = step if kind == "int" else float(step)
    return Dimension(key, kind, low=low, high=high, log=log, step=step)
