"""Field checks for controller parameter classes that call them by name (kept for those).

A parameter class declares each field's range beside it and checks them all with
:func:`epuck_swarm.validation.check` (``controllers/naive.py`` shows how). These helpers do
the same for named fields of a class that does not declare them, with the same one-line
ConfigErrors naming ``section.field``.
"""

from __future__ import annotations

from typing import Any

from epuck_swarm.errors import ConfigError
from epuck_swarm.validation import above, at_least, between, one_of, require


def fail(section: str, name: str, value: object, allowed: str) -> None:
    """Raise the ConfigError for ``section.name``."""
    raise ConfigError(f"{section}.{name}", value, allowed)


def steps(section: str, obj: Any, *names: str) -> None:
    """Each named field is a whole number of steps >= 1."""
    for n in names:
        require(section, n, getattr(obj, n), int, at_least(1, unit="steps"))


def positive(section: str, obj: Any, *names: str) -> None:
    """Each named field is a finite number > 0."""
    for n in names:
        require(section, n, getattr(obj, n), float, above(0))


def unit(section: str, obj: Any, *names: str) -> None:
    """Each named field is a number in [0, 1]."""
    for n in names:
        require(section, n, getattr(obj, n), float, between(0, 1))


def flag(section: str, obj: Any, *names: str) -> None:
    """Each named field is a bool."""
    for n in names:
        require(section, n, getattr(obj, n), bool)


def choice(section: str, obj: Any, name: str, allowed: tuple[str, ...]) -> None:
    """The named field is one of ``allowed``."""
    require(section, name, getattr(obj, name), str, one_of(*allowed))
