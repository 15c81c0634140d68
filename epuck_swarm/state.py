"""State by declaration: what each part of a trial saves in a checkpoint, by name and type.

A part of a trial that a checkpoint saves (a backend, a swarm program, a controller, the
recorder, the fault injector) lists its state in ``CHECKPOINT_STATE``: one :class:`Field`
per value, with the dtype and shape it is saved as. The checkpoint is those values as
arrays, with the declarations in its header (``epuck_swarm.checkpoint``); the combined
declaration of every built-in part is held by a schema test, so that what a checkpoint holds
cannot change without its format number.

A field is, by default, the attribute of its name (``attr`` names another one, dotted for an
attribute of an attribute): read when saving, and set on the part a fresh trial built from
the same configuration when restoring. Values come back as the types they are saved from:
a shape of ``()`` as a Python number (or a member of the field's ``enum``), a
:data:`GENERATOR` by setting the live generator's state in place, a :data:`RAGGED` axis as
lists, and any other shape as the container the fresh attribute holds (a list, a tuple or an
array). A part whose state does not map onto its attributes defines
``checkpoint_state() -> {name: value}`` and ``restore_state(values)`` instead, and uses
:func:`read` and :func:`write` for the fields that do.

Shapes name their lengths with integers or symbols: :data:`N_ROBOTS` and :data:`SIZE` are
the trial's, any other symbol is a length the part chooses (the same within the part).
"""

from __future__ import annotations

import enum
import operator
import typing
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

#: The swarm size.
N_ROBOTS = "n_robots"
#: The world's side (cells).
SIZE = "size"
#: A last axis whose rows have lengths of their own (per-robot lists); saved as the values
#: one after another and each row's length.
RAGGED = "ragged"
#: A numpy Generator on PCG64: its bit generator's state, six uint64 words a generator
#: (state and increment high and low, has_uint32, uinteger), set in place on restore.
GENERATOR = "pcg64"
_WORDS = 6
_MASK = (1 << 64) - 1
#: The dtypes a field may have: numpy's numbers, ``str`` (unicode) and :data:`GENERATOR`.
DTYPES = (
    "bool",
    "int8",
    "int16",
    "int32",
    "int64",
    "uint8",
    "uint64",
    "float64",
    "str",
    GENERATOR,
)


@dataclass(frozen=True)
class Field:
    """One value a part saves.

    Attributes:
        name: its name in the checkpoint (``<part>/<name>.npy``).
        dtype: one of :data:`DTYPES`.
        shape: its lengths, integers or symbols (:data:`N_ROBOTS`, :data:`SIZE`, a symbol of
            the part's own; :data:`RAGGED` only last).
        enum: an Enum whose members the (integer) values stand for: an IntEnum member is
            saved as its value, any other as its index in the Enum.
        attr: the attribute it is read from and restored to (dotted: of an attribute);
            None: ``name``.
    """

    name: str
    dtype: str
    shape: tuple[int | str, ...] = ()
    enum: type[enum.Enum] | None = None
    attr: str | None = None

    def __post_init__(self):
        if self.dtype not in DTYPES:
            raise TypeError(f"field {self.name}: dtype {self.dtype!r} is not one of {DTYPES}")
        if RAGGED in self.shape[:-1] or (RAGGED in self.shape and len(self.shape) > 2):
            raise TypeError(f"field {self.name}: {RAGGED!r} is the last of at most two axes")
        if self.enum is not None and not self.dtype.startswith("int"):
            raise TypeError(f"field {self.name}: an enum field has an integer dtype")

    @property
    def getter(self) -> Any:
        """Reads the field's attribute from a part."""
        return operator.attrgetter(self.attr or self.name)

    def stacked(self) -> Field:
        """The field of a whole swarm of per-robot values (:data:`N_ROBOTS` first)."""
        return Field(self.name, self.dtype, (N_ROBOTS, *self.shape), self.enum, self.attr)

    def signature(self) -> str:
        """The declaration in one line: ``name: dtype[shape]``, with the enum's members."""
        text = f"{self.name}: {self.dtype}[{', '.join(str(n) for n in self.shape)}]"
        if self.enum is not None:
            text += f" {self.enum.__name__}({', '.join(_members(self.enum))})"
        return text

    def describe(self) -> dict[str, Any]:
        """Its declaration as plain data (a checkpoint's header)."""
        out: dict[str, Any] = {"name": self.name, "dtype": self.dtype, "shape": list(self.shape)}
        if self.enum is not None:
            out["enum"] = _members(self.enum)
        return out


def _members(e: type[enum.Enum]) -> list[str]:
    """An enum's members as saved: an IntEnum's with their values, any other's in order."""
    if issubclass(e, enum.IntEnum):
        return [f"{m.name}={m.value}" for m in e]
    return [m.name for m in e]


def columns(dtype: str, *names: str, shape: tuple[int | str, ...] = ()) -> tuple[Field, ...]:
    """Fields of one value per robot each, ``(n_robots, *shape)`` (a swarm's columns)."""
    return tuple(Field(n, dtype, (N_ROBOTS, *shape)) for n in names)


def fields_of(part: Any) -> tuple[Field, ...]:
    """The fields ``part`` declares (a TypeError if it declares none)."""
    declared = getattr(part, "CHECKPOINT_STATE", None)
    if declared is None:
        raise TypeError(f"{qualname(type(part))} declares no CHECKPOINT_STATE")
    return tuple(declared)


def qualname(cls: type) -> str:
    """``module:Class``, how a checkpoint names the class of a part."""
    return f"{cls.__module__}:{cls.__qualname__}"


def class_of(part: Any) -> str:
    """The class a checkpoint names for a part (a :class:`Swarm`'s robots')."""
    return qualname(getattr(part, "saved_class", type(part)))


# --------------------------------------------------------------------------- values
def generator_words(rng: np.random.Generator) -> list[int]:
    """The six words of a PCG64 generator's state (:data:`GENERATOR`)."""
    bits = rng.bit_generator
    if type(bits).__name__ != "PCG64":
        raise TypeError(f"a {type(bits).__name__} generator cannot be saved (PCG64 only)")
    s = bits.state
    st, inc = s["state"]["state"], s["state"]["inc"]
    return [st >> 64, st & _MASK, inc >> 64, inc & _MASK, s["has_uint32"], s["uinteger"]]


def set_generator(rng: np.random.Generator, words: Sequence[int]) -> None:
    """Set a PCG64 generator's state from :func:`generator_words`, in place."""
    w = [int(x) for x in words]
    rng.bit_generator.state = {
        "bit_generator": "PCG64",
        "state": {"state": (w[0] << 64) | w[1], "inc": (w[2] << 64) | w[3]},
        "has_uint32": w[4],
        "uinteger": w[5],
    }


def _code(f: Field, v: Any) -> int:
    e = f.enum
    assert e is not None
    return int(v.value) if issubclass(e, enum.IntEnum) else list(e).index(v)


def _member(f: Field, code: int) -> Any:
    e = f.enum
    assert e is not None
    return e(code) if issubclass(e, enum.IntEnum) else list(e)[code]


def suffixes(f: Field) -> tuple[str, ...]:
    """The arrays a field is saved as: its values, and a ragged field's row lengths."""
    return ("", "#lengths") if f.shape and f.shape[-1] == RAGGED else ("",)


def encode(f: Field, value: Any) -> dict[str, np.ndarray]:
    """The arrays of one field's value: ``{"": values}``, and ``{"#lengths": ...}`` if ragged."""
    if f.shape and f.shape[-1] == RAGGED:
        rows = list(value) if len(f.shape) == 2 else [value]
        lengths = np.array([len(r) for r in rows], dtype=np.int64)
        flat = [x for r in rows for x in r]
        inner = Field(f.name, f.dtype, (), f.enum)
        values = _encode_plain(inner, flat, many=True)
        return {"": values, "#lengths": lengths.reshape([len(rows)] if rows else [0])}
    return {"": _encode_plain(f, value)}


def _encode_plain(f: Field, value: Any, many: bool = False) -> np.ndarray:
    if f.dtype == GENERATOR:
        if isinstance(value, np.random.Generator):
            return np.array(generator_words(value), dtype=np.uint64)
        return np.array([generator_words(g) for g in value], dtype=np.uint64).reshape(-1, _WORDS)
    if f.enum is not None:
        if many or (f.shape and not isinstance(value, enum.Enum)):
            return np.array([_code(f, v) for v in value], dtype=f.dtype)
        return np.array(_code(f, value), dtype=f.dtype)
    if f.dtype == "str":
        return np.array(value, dtype=np.str_).reshape(np.shape(value))
    return np.asarray(value, dtype=f.dtype)


def decode(f: Field, arrays: Mapping[str, np.ndarray], like: Any = None) -> Any:
    """A field's value from its arrays, as the type ``like`` (the fresh value) holds.

    A :data:`GENERATOR` comes back as its words (:func:`write` sets them in place).
    """
    a = arrays[""]
    if f.shape and f.shape[-1] == RAGGED:
        lengths = arrays["#lengths"].tolist()
        values = _decode_many(f, a)
        out, start = [], 0
        for n in lengths:
            out.append(values[start : start + n])
            start += n
        return out[0] if len(f.shape) == 1 else out
    if f.dtype == GENERATOR:
        return a
    if not f.shape:
        return _member(f, int(a)) if f.enum is not None else a.item()
    if f.enum is not None:
        return _decode_many(f, a)
    if isinstance(like, list):
        return a.tolist()
    if isinstance(like, tuple):
        return tuple(a.tolist())
    return a.copy()


def rows(f: Field, arrays: Mapping[str, np.ndarray]) -> list[dict[str, np.ndarray]]:
    """Each robot's arrays of a swarm's field (``Field.stacked``), as one robot's field's."""
    a = arrays[""]
    if f.shape[-1] != RAGGED:
        return [{"": x} for x in a]
    lengths = arrays["#lengths"]
    ends = np.cumsum(lengths).tolist()
    return [
        {"": a[end - n : end], "#lengths": lengths[i : i + 1]}
        for i, (n, end) in enumerate(zip(lengths.tolist(), ends, strict=True))
    ]


def _decode_many(f: Field, a: np.ndarray) -> list[Any]:
    if f.enum is not None:
        return [_member(f, c) for c in a.tolist()]
    return a.tolist()


# ---------------------------------------------------------------------- validation
def check(
    fields: Iterable[Field],
    arrays: Mapping[str, Mapping[str, np.ndarray]],
    lengths: Mapping[str, int],
    where: str,
) -> None:
    """Hold saved arrays to their declaration: members, dtypes and shapes.

    Args:
        fields: the declaration.
        arrays: ``{field name: {"": values, "#lengths": ...}}``.
        lengths: the trial's symbols (:data:`N_ROBOTS`, :data:`SIZE`); the part's own
            symbols are bound by their first use.
        where: the part's name, for messages.

    Raises:
        ValueError: naming the first field that does not match.
    """
    bound = dict(lengths)
    fields = list(fields)
    if set(arrays) != {f.name for f in fields}:
        raise ValueError(
            f"holds {where} fields {sorted(arrays)}, declared {[f.name for f in fields]}"
        )
    for f in fields:
        parts = arrays[f.name]
        ragged = bool(f.shape) and f.shape[-1] == RAGGED
        if set(parts) != ({"", "#lengths"} if ragged else {""}):
            raise ValueError(f"holds {where}.{f.name} without its arrays")
        a = parts[""]
        _check_dtype(f, a, f"{where}.{f.name}")
        if ragged:
            lens = parts["#lengths"]
            outer = f.shape[:-1]
            _check_shape(outer, lens.shape if outer else (), bound, f"{where}.{f.name}")
            if lens.dtype != np.int64 or lens.ndim > 1 or (lens < 0).any():
                raise ValueError(f"holds {where}.{f.name} with bad row lengths")
            if int(lens.sum()) != a.shape[0] or a.ndim != 1:
                raise ValueError(f"holds {where}.{f.name} whose rows do not add up")
            continue
        shape = a.shape[:-1] if f.dtype == GENERATOR else a.shape
        if f.dtype == GENERATOR and (a.ndim == 0 or a.shape[-1] != _WORDS):
            raise ValueError(f"holds {where}.{f.name}, not a generator's {_WORDS} words")
        _check_shape(f.shape, shape, bound, f"{where}.{f.name}")


def _check_dtype(f: Field, a: np.ndarray, name: str) -> None:
    if f.dtype == "str":
        ok = a.dtype.kind == "U"
    elif f.dtype == GENERATOR:
        ok = a.dtype == np.uint64
    else:
        ok = a.dtype == np.dtype(f.dtype)
    if not ok:
        raise ValueError(f"holds {name} as {a.dtype}, declared {f.dtype}")


def _check_shape(
    declared: Sequence[int | str], shape: Sequence[int], bound: dict[str, int], name: str
) -> None:
    if len(declared) != len(shape):
        raise ValueError(f"holds {name} of shape {tuple(shape)}, declared {tuple(declared)}")
    for want, got in zip(declared, shape, strict=True):
        if isinstance(want, str):
            want = bound.setdefault(want, got)
        if want != got:
            raise ValueError(
                f"holds {name} of shape {tuple(shape)}, declared {tuple(declared)} "
                f"with {', '.join(f'{k} = {v}' for k, v in bound.items())}"
            )


# ------------------------------------------------------------------ reading, writing
def read(part: Any, fields: Iterable[Field]) -> dict[str, Any]:
    """The values of ``fields`` read from ``part``'s attributes."""
    return {f.name: f.getter(part) for f in fields}


def write(part: Any, fields: Iterable[Field], values: Mapping[str, Any]) -> None:
    """Set ``fields`` on ``part``'s attributes (generators in place) from decoded values."""
    for f in fields:
        v = values[f.name]
        *path, last = (f.attr or f.name).split(".")
        owner = operator.attrgetter(".".join(path))(part) if path else part
        if f.dtype == GENERATOR:
            live = getattr(owner, last)
            if isinstance(live, np.random.Generator):
                set_generator(live, v)
            else:
                for g, words in zip(live, v, strict=True):
                    set_generator(g, words)
            continue
        setattr(owner, last, v)


def plain(fields: Iterable[Field], *custom: str) -> tuple[Field, ...]:
    """The fields that are plain attributes: all but the ``custom`` ones."""
    return tuple(f for f in fields if f.name not in custom)


def save_part(part: Any, fields: Sequence[Field]) -> dict[str, Any]:
    """A part's values: its ``checkpoint_state()``, or its attributes (:func:`read`)."""
    own = getattr(part, "checkpoint_state", None)
    return own() if own is not None else read(part, fields)


def restore_part(part: Any, fields: Sequence[Field], values: Mapping[str, Any]) -> None:
    """Lay decoded values over a fresh part: its ``restore_state``, or :func:`write`."""
    own = getattr(part, "restore_state", None)
    if own is not None:
        own(values)
    else:
        write(part, fields, values)


def likes(part: Any, fields: Sequence[Field]) -> dict[str, Any]:
    """The fresh values of a part's fields (the containers decoded values take), or None."""
    out: dict[str, Any] = {}
    for f in fields:
        try:
            out[f.name] = f.getter(part)
        except AttributeError:
            out[f.name] = None
    return out


def save(part: Any) -> dict[str, dict[str, np.ndarray]]:
    """A part's arrays now, by field (:func:`encode`)."""
    fields = fields_of(part)
    values = save_part(part, fields)
    return {f.name: encode(f, values[f.name]) for f in fields}


def restore(part: Any, arrays: Mapping[str, Mapping[str, np.ndarray]]) -> None:
    """Lay a part's saved arrays (checked: :func:`check`) over the fresh part."""
    fields = fields_of(part)
    own = getattr(part, "restore_arrays", None)
    if own is not None:
        own(arrays)
        return
    like = likes(part, fields)
    restore_part(part, fields, {f.name: decode(f, arrays[f.name], like[f.name]) for f in fields})


class Swarm:
    """Per-robot parts (a swarm's controllers) as one part: each field stacked over robots.

    Args:
        robots: the parts, all of one class.
        fields: what that class saves of one robot.
    """

    def __init__(self, robots: Sequence[Any], fields: Sequence[Field]):
        self.robots = list(robots)
        self.robot_fields = tuple(fields)
        self.CHECKPOINT_STATE = tuple(f.stacked() for f in self.robot_fields)

    @property
    def saved_class(self) -> type:
        """The robots' class (a checkpoint names it)."""
        return type(self.robots[0]) if self.robots else type(None)

    def checkpoint_state(self) -> dict[str, list[Any]]:
        """Every robot's values, field by field."""
        rows = [save_part(r, self.robot_fields) for r in self.robots]
        return {f.name: [row[f.name] for row in rows] for f in self.robot_fields}

    def restore_arrays(self, arrays: Mapping[str, Mapping[str, np.ndarray]]) -> None:
        """Lay each robot's rows over its fresh part."""
        split = {
            f.name: rows(s, arrays[f.name])
            for f, s in zip(self.robot_fields, self.CHECKPOINT_STATE, strict=True)
        }
        for i, r in enumerate(self.robots):
            like = likes(r, self.robot_fields)
            values = {f.name: decode(f, split[f.name][i], like[f.name]) for f in self.robot_fields}
            restore_part(r, self.robot_fields, values)


# ------------------------------------------------------------------------ messages
class MessageLayout:
    """How a message type's payloads are saved: one row of floats each.

    A message type is a NamedTuple whose fields are numbers (float, int, bool), IntEnum
    members or fixed-length tuples of numbers; its row is those values in field order.
    """

    def __init__(self, message_type: type):
        names = getattr(message_type, "_fields", None)
        if names is None:
            raise TypeError(f"whose message type {message_type!r} is not a NamedTuple")
        hints = typing.get_type_hints(message_type)
        self.type = message_type
        #: ``(name, the types of its numbers, whether it is a tuple)`` per field.
        self.fields: list[tuple[str, tuple[Any, ...], bool]] = []
        for name in names:
            t = hints.get(name)
            many = typing.get_origin(t) is tuple
            parts = typing.get_args(t) if many else (t,)
            if not parts or not all(_saveable_number(x) for x in parts):
                raise TypeError(
                    f"whose message field {message_type.__name__}.{name} is {t!r}, not a "
                    "number, an IntEnum or a fixed tuple of numbers"
                )
            self.fields.append((name, parts, many))

    @property
    def width(self) -> int:
        """Floats per row."""
        return sum(len(parts) for _, parts, _ in self.fields)

    def row(self, message: Any) -> list[float]:
        """A message as its row of floats."""
        out: list[float] = []
        for (_, _, many), value in zip(self.fields, message, strict=True):
            out.extend(float(v) for v in (value if many else (value,)))
        return out

    def of(self, row: Sequence[float]) -> Any:
        """The message a row stands for."""
        it = iter(row)
        values = [
            tuple(_number(p, next(it)) for p in parts) if many else _number(parts[0], next(it))
            for _, parts, many in self.fields
        ]
        return self.type(*values)

    def describe(self) -> list[str]:
        """The row's layout in words (the schema)."""
        out = []
        for name, parts, many in self.fields:
            types = ", ".join(p.__name__ for p in parts)
            out.append(f"{name}: {f'tuple[{types}]' if many else types}")
        return out


def _saveable_number(t: Any) -> bool:
    return t in (float, int, bool) or (isinstance(t, type) and issubclass(t, enum.IntEnum))


def _number(t: Any, v: float) -> Any:
    if t is float:
        return float(v)
    return t(int(v))


def message_layout(message_type: type) -> MessageLayout:
    """The row layout of a message type (a TypeError if its payloads cannot be saved)."""
    return MessageLayout(message_type)
