"""Validation of controller parameter dataclasses, as one-line ConfigErrors.

The messages name the field as the user writes it (``honey_bee.t_wait``), so a bad
``--param`` value or scenario key fails on one line with exit code 2.
"""

from __future__ import annotations

import math
from typing import Any

from epuck_swarm.errors import ConfigError


def fail(section: str, name: str, value: object, allowed: str) -> None:
    """Raise the ConfigError for ``section.name``."""
    raise ConfigError(f"{section}.{name}", value, allowed)


_fail = fail


def steps(section: str, obj: Any, *names: str) -> None:
    """Each named field is a whole number of steps >= 1."""
    for n in names:
        v = getattr(obj, n)
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            _fail(section, n, v, "an integer >= 1 (steps)")


def positive(section: str, obj: Any, *names: str) -> None:
    """Each named field is a finite number > 0."""
    for n in names:
        v = getattr(obj, n)
        ok = isinstance(v, int | float) and not isinstance(v, bool)
        if not (ok and math.isfinite(v) and v > 0):
            _fail(section, n, v, "a number > 0")


def unit(section: str, obj: Any, *names: str) -> None:
    """Each named field is a number in [0, 1]."""
    for n in names:
        v = getattr(obj, n)
        ok = isinstance(v, int | float) and not isinstance(v, bool)
        if not (ok and 0 <= v <= 1):
            _fail(section, n, v, "a number in [0, 1]")


def flag(section: str, obj: Any, *names: str) -> None:
    """Each named field is a bool."""
    for n in names:
        v = getattr(obj, n)
        if not isinstance(v, bool):
            _fail(section, n, v, "true or false")


def choice(section: str, obj: Any, name: str, allowed: tuple[str, ...]) -> None:
    """The named field is one of ``allowed``."""
    v = getattr(obj, name)
    if v not in allowed:
        _fail(section, name, v, ", ".join(allowed))
