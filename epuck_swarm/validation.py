"""One validation layer: each field's kind and range declared beside it, checked by one function.

A configuration dataclass (the engine's sections, ``faults``, a controller's parameters, the
run itself) declares each field's type and, where its values are bounded, an ``Annotated``
rule, and its ``__post_init__`` calls :func:`check`::

    @dataclass(frozen=True)
    class Physics:
        cruise_speed: Annotated[float, above(0)] = 0.1
        ticks_per_step: Annotated[int, between(1, 1000)] = 7
        reverse: Annotated[str, one_of("confined", "never")] = "confined"

        def __post_init__(self):
            check(self, "physics")

A field without a rule (``swap: bool = True``) is checked by its type alone, which says what
a value must be: a ``bool`` field takes only true or false; an ``int`` field an integer that
is not a bool; a ``float`` field a finite integer or float that is not a bool (kept as a
float); a ``str`` field a string. Scenario files, designs, tuning
spaces and code all reach the dataclass with typed values; ``--param`` text is the only input
read from strings, at that boundary (:func:`parse_field`), so a TOML string where a number
belongs is the wrong type. Every refusal is one :class:`~epuck_swarm.errors.ConfigError`
naming ``section.field`` and the allowed values; nothing is clamped.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import types
import typing
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Annotated, Any, TypeGuard

from .errors import ConfigError

__all__ = [
    "OneOf",
    "Range",
    "Rule",
    "above",
    "as_flag",
    "at_least",
    "between",
    "Declared",
    "check",
    "declared",
    "describe",
    "field_kind",
    "is_file_field",
    "is_integer",
    "is_number",
    "one_of",
    "FILE",
    "parse_field",
    "require",
]


_BIG = sys.float_info.max


def is_number(v: object) -> TypeGuard[int | float]:
    """A finite real number, not a bool (``True`` is an int, and ``x = true`` is no length).

    An int too large for a float is not one either.
    """
    if isinstance(v, float):
        return math.isfinite(v)
    return isinstance(v, int) and not isinstance(v, bool) and -_BIG <= v <= _BIG


def is_integer(v: object) -> TypeGuard[int]:
    """An int that is not a bool."""
    return isinstance(v, int) and not isinstance(v, bool)


#: How bounds are written in messages (a fraction of a turn reads better than its digits).
_NAMED = {math.pi: "pi", 2 * math.pi: "2 pi"}


def _show(v: float) -> str:
    return _NAMED.get(v) or (str(v) if isinstance(v, int) else f"{v:g}")


@dataclass(frozen=True)
class Range:
    """The numbers a numeric field allows.

    Attributes:
        low: the smallest allowed value, or None for no lower bound.
        high: the largest allowed value, or None for no upper bound.
        low_open: ``low`` itself is refused.
        high_open: ``high`` itself is refused.
        unit: what the number counts (``steps``, ``cells``, ``radians``), for the message.
        odd: only odd integers.
        note: why the range is what it is, added to the message in parentheses.
        slack: how far above ``high`` a value may lie and still count as ``high`` (rounding).
    """

    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    unit: str = ""
    odd: bool = False
    note: str = ""
    slack: float = 0.0

    def holds(self, v: float) -> bool:
        """Whether ``v`` (a number of the field's kind) lies in the range."""
        lo, hi = self.low, self.high
        if lo is not None and (v <= lo if self.low_open else v < lo):
            return False
        if hi is not None and (v >= hi if self.high_open else v > hi + self.slack):
            return False
        return not self.odd or v % 2 == 1

    def describe(self, kind: type) -> str:
        """The allowed values in words: ``an integer in [1, 1000]``, ``a number > 0``."""
        if kind is int:
            noun = f"a whole number of {self.unit}" if self.unit else "an integer"
            if self.odd:
                noun = f"an odd number of {self.unit}" if self.unit else "an odd integer"
        else:
            noun = f"a number of {self.unit}" if self.unit else "a number"
        lo, hi = self.low, self.high
        if lo is not None and hi is not None:
            left, right = "(" if self.low_open else "[", ")" if self.high_open else "]"
            text = f"{noun} in {left}{_show(lo)}, {_show(hi)}{right}"
        elif lo is not None:
            text = f"{noun} {'>' if self.low_open else '>='} {_show(lo)}"
        elif hi is not None:
            text = f"{noun} {'<' if self.high_open else '<='} {_show(hi)}"
        else:
            text = noun if kind is int else f"a finite {noun[2:]}"
        return f"{text} ({self.note})" if self.note else text


@dataclass(frozen=True)
class OneOf:
    """The strings a field allows.

    Attributes:
        choices: the allowed values.
        full: a function giving every allowed value, asked only when a value is not among
            ``choices`` (a list known only once every controller is imported), or None.
    """

    choices: tuple[str, ...]
    full: Callable[[], Sequence[str]] | None = None

    def holds(self, v: str) -> bool:
        """Whether ``v`` is allowed."""
        return v in self.choices or (self.full is not None and v in self.full())

    def describe(self, kind: type) -> str:
        """The allowed values: ``stopped, all``."""
        return ", ".join(map(str, self.full() if self.full is not None else self.choices))


Rule = Range | OneOf


def above(low: float, **kw: Any) -> Range:
    """Numbers > ``low``; keywords as :class:`Range` (``high``, ``unit``, ...)."""
    return Range(low, low_open=True, **kw)


def at_least(low: float, **kw: Any) -> Range:
    """Numbers >= ``low``; keywords as :class:`Range`."""
    return Range(low, **kw)


def between(low: float, high: float, **kw: Any) -> Range:
    """Numbers in [``low``, ``high``]; keywords as :class:`Range` (``low_open``, ...)."""
    return Range(low, high, **kw)


def one_of(*choices: str, full: Callable[[], Sequence[str]] | None = None) -> OneOf:
    """One of ``choices`` (or of ``full()``, asked only for a value not among them)."""
    return OneOf(tuple(choices), full)


#: The field types checked by their kind; any other type (a dict, a nested section) is not.
KINDS = (bool, int, float, str)
_NOUNS = {bool: "true or false", int: "an integer", float: "a finite number", str: "a string"}


def _is_bool(v: object) -> bool:
    return isinstance(v, bool)


def _is_str(v: object) -> bool:
    return isinstance(v, str)


_IS = {bool: _is_bool, int: is_integer, float: is_number, str: _is_str}


@dataclass(frozen=True)
class Declared:
    """What a field declares: its kind, whether None is allowed, and its rules.

    Read from the type hint (``Annotated[float, between(0, 1)]``, ``int | None``) by
    :func:`declared`; :func:`check` holds a value to it, the controller checker derives its
    bad values from it and ``epuck-swarm controllers`` lists it.

    Attributes:
        name: the field's name.
        kind: bool, int, float or str; None for a type that is not checked (a dict, a
            tuple, a nested section).
        optional: None is allowed (the hint is ``X | None``).
        rules: the :class:`Range` and :class:`OneOf` rules of its ``Annotated`` hint.
    """

    name: str
    kind: type | None
    optional: bool
    rules: tuple[Rule, ...]

    def fits(self, v: Any) -> bool:
        """Whether ``v`` is a value of the field: its kind (or None if optional), its rules."""
        if v is None and self.optional or self.kind is None:
            return True
        if not _IS[self.kind](v):
            return False
        for r in self.rules:
            if not r.holds(v):
                return False
        return True

    def describe(self) -> str:
        """The allowed values in words, as a ConfigError says them."""
        if self.kind is None:
            return "any value"
        text = _NOUNS[self.kind]
        if self.rules:
            text = " and ".join(r.describe(self.kind) for r in self.rules)
        return f"{text}, or nothing" if self.optional else text


class _File:
    """The mark of a ``str`` field that names a file (``Annotated[str, FILE]``).

    Not a rule: the field's ``__post_init__`` checks the file itself. A design reads the
    mark to take such a field's relative levels as relative to the design file, as it takes
    its ``world`` and ``controller`` keys.
    """

    def __repr__(self) -> str:
        return "FILE"


#: Marks a ``str`` field whose value is a path to a file (see :class:`_File`).
FILE = _File()


def is_file_field(cls: type, name: str) -> bool:
    """Whether field ``name`` of the dataclass ``cls`` is marked ``Annotated[str, FILE]``."""
    hint = typing.get_type_hints(cls, include_extras=True).get(name)
    return typing.get_origin(hint) is Annotated and any(
        m is FILE for m in typing.get_args(hint)[1:]
    )


def _unwrap(hint: Any) -> tuple[Any, tuple[Rule, ...]]:
    if typing.get_origin(hint) is Annotated:
        hint, *meta = typing.get_args(hint)
        return hint, tuple(m for m in meta if isinstance(m, Range | OneOf))
    return hint, ()


def _field_of(name: str, hint: Any) -> Declared:
    """A field's declaration from ``Annotated[X, rules]``, ``X | None`` or both."""
    hint, rules = _unwrap(hint)
    optional = False
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        optional = len(args) < len(typing.get_args(hint))
        hint = args[0] if len(args) == 1 else None
        hint, inner = _unwrap(hint)
        rules += inner
    return Declared(name, hint if hint in KINDS else None, optional, rules)


#: Each checked class's fields, read from its type hints the first time it is checked.
_FIELDS: dict[type, dict[str, Declared]] = {}


def declared(cls: type) -> dict[str, Declared]:
    """Every init field of the dataclass ``cls`` as checked, read once from its type hints."""
    out = _FIELDS.get(cls)
    if out is None:
        hints = typing.get_type_hints(cls, include_extras=True)
        fields = dataclasses.fields(cls)
        out = _FIELDS[cls] = {f.name: _field_of(f.name, hints[f.name]) for f in fields if f.init}
    return out


def as_flag(name: str) -> str:
    """A RunSpec field as the user writes its flag: ``swarm_density`` -> ``--swarm-density``."""
    return "--" + name.replace("_", "-")


def check(obj: Any, section: str, label: Callable[[str], str] | None = None) -> None:
    """Check every field of the dataclass ``obj`` against its type hint and declared rules.

    An integer given for a float field becomes a float (the frozen instance is updated).

    Args:
        obj: the instance (called from its ``__post_init__``).
        section: the name its fields go by (``physics``, ``honey_bee``).
        label: how a field is named in the error; ``section.field`` by default.

    Raises:
        ConfigError: naming the first bad field and its allowed values.
    """
    for name, f in declared(type(obj)).items():
        v = getattr(obj, name)
        if not f.fits(v):
            raise ConfigError(label(name) if label else f"{section}.{name}", v, f.describe())
        if f.kind is float and type(v) is not float and v is not None:
            object.__setattr__(obj, name, float(v))


def require(section: str, name: str, value: object, kind: type, *rules: Rule) -> None:
    """Check one value as a field of ``kind`` with ``rules`` (where no declaration is read).

    For code that names the fields it checks, such as :mod:`epuck_swarm.controllers.checks`.

    Raises:
        ConfigError: naming ``section.name`` and the allowed values.
    """
    f = Declared(name, kind, False, rules)
    if not f.fits(value):
        raise ConfigError(f"{section}.{name}", value, f.describe())


def describe(cls: type, name: str) -> str:
    """The allowed values of field ``name`` of the dataclass ``cls``, in words."""
    return declared(cls)[name].describe()


def field_kind(cls: type, section: str, name: str, value: object = None) -> type | None:
    """The kind (bool, int, float, str or None) of field ``name`` of ``cls``.

    Raises:
        ConfigError: ``section.name`` is no field of ``cls`` (``value`` is what was given).
    """
    fields = declared(cls)
    if name not in fields:
        raise ConfigError(
            f"{section}.{name}", value, f"a field of {section}: {', '.join(sorted(fields))}"
        )
    return fields[name].kind


_TRUE, _FALSE = ("true", "yes", "1"), ("false", "no", "0")


def parse_field(cls: type, section: str, name: str, text: str) -> Any:
    """``--param section.name=text``: the text as a value of the field's kind.

    The only place a string becomes a number or a bool. The value is checked when the
    dataclass is built; text that is no value of the kind at all fails here.

    Raises:
        ConfigError: naming ``section.name``: no such field, or text of another kind.
    """
    kind = field_kind(cls, section, name, text)
    word = text.strip()
    if kind is bool:
        if word.lower() in _TRUE + _FALSE:
            return word.lower() in _TRUE
        raise ConfigError(f"{section}.{name}", text, "a bool: true or false (yes/no, 1/0)")
    try:
        if kind is int:
            return int(word)
        if kind is float:
            return float(word)
    except ValueError:
        raise ConfigError(f"{section}.{name}", text, describe(cls, name)) from None
    return text
