"""What each controller declares, as plain data: origin, backends, states, every parameter.

``epuck-swarm controllers`` prints it and ``--json`` gives it whole; everything is read from
the ``ControllerSpec`` and the parameter dataclass's own declaration (its ``Annotated``
rules, defaults and docstring), so the listing cannot disagree with what a run accepts.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import re
from typing import Any

from . import registry, validation
from .backends import BACKENDS
from .validation import OneOf, Range

_ATTRIBUTE = re.compile(r"^(\s*)(\w+):\s*(.*)$")


def attribute_docs(cls: type) -> dict[str, str]:
    """Each field's text in the ``Attributes:`` sections of ``cls`` and its bases."""
    out: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        doc = inspect.cleandoc(klass.__dict__.get("__doc__") or "")
        lines = doc.splitlines()
        if "Attributes:" not in lines:
            continue
        name, indent = None, None
        for line in lines[lines.index("Attributes:") + 1 :]:
            if not line.strip():
                continue
            m = _ATTRIBUTE.match(line)
            if m and (indent is None or len(m.group(1)) == indent):
                indent = len(m.group(1))
                name = m.group(2)
                out[name] = m.group(3).strip()
            elif name is not None and line.startswith(" " * ((indent or 0) + 1)):
                out[name] += " " + line.strip()
            else:
                break
    return out


def _number(v: float | None) -> float | None:
    return None if v is None or not math.isfinite(v) else v


def parameter(field: validation.Declared, default: Any, doc: str) -> dict[str, Any]:
    """One parameter as data: name, kind, default, unit, allowed values (words and rules)."""
    ranges = [r for r in field.rules if isinstance(r, Range)]
    choices = [r for r in field.rules if isinstance(r, OneOf)]
    out: dict[str, Any] = {
        "name": field.name,
        "type": field.kind.__name__ if field.kind is not None else None,
        "default": default,
        "unit": next((r.unit for r in ranges if r.unit), None),
        "allowed": field.describe(),
        "optional": field.optional,
    }
    if ranges:
        r = ranges[0]
        out["range"] = {
            "low": _number(r.low),
            "high": _number(r.high),
            "low_open": r.low_open,
            "high_open": r.high_open,
            "odd": r.odd,
        }
    if choices:
        c = choices[0]
        out["choices"] = list(c.full() if c.full is not None else c.choices)
    out["doc"] = doc
    return out


def parameters(params_type: type) -> list[dict[str, Any]]:
    """Every field of a parameter dataclass, in declaration order, as :func:`parameter`."""
    defaults = params_type()
    docs = attribute_docs(params_type)
    fields = validation.declared(params_type)
    return [
        parameter(fields[f.name], getattr(defaults, f.name), docs.get(f.name, ""))
        for f in dataclasses.fields(params_type)
        if f.name in fields
    ]


def describe(name: str) -> dict[str, Any]:
    """Everything the controller ``name`` declares (loading it if it is a plugin)."""
    spec = registry.get(name)
    return {
        "name": spec.name,
        "origin": registry.origin(name).as_dict(),
        "backends": list(spec.backends or BACKENDS),
        "states": list(spec.states),
        "roles": list(spec.roles),
        "broadcasts": getattr(spec.message_type, "__name__", None),
        "backend_defaults": {b: dict(v) for b, v in spec.backend_defaults.items()},
        "parameters": parameters(spec.params_type),
    }


def every() -> list[dict[str, Any]]:
    """:func:`describe` of every controller name (a name two packages declare fails)."""
    return [describe(name) for name in registry.names()]
