"""What a checkpoint may hold: every built-in part's declaration, with the format number.

The schema is computed from the code (each part's ``CHECKPOINT_STATE``; a swarm program's
state and role names, which its codes stand for; a message type's row) and committed as
``tests/data/checkpoint_schema.json``. ``tests/test_checkpoint_schema.py`` recomputes it:
a declaration that changes while ``checkpoint.FORMAT`` stays the same fails there, since
older checkpoints would then be read as something they are not. After a deliberate change,
bump ``FORMAT`` and regenerate::

    python -m epuck_swarm.checkpoint_schema --write tests/data/checkpoint_schema.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from . import catalogue, registry, state
from .checkpoint import FORMAT, Outbox
from .contract import Kind
from .seeding import robot_streams

#: The command that rewrites the committed schema.
REGENERATE = "python -m epuck_swarm.checkpoint_schema --write tests/data/checkpoint_schema.json"


def _part(cls: type, fields: Any = None) -> dict[str, Any]:
    declared = cls.CHECKPOINT_STATE if fields is None else fields  # type: ignore[attr-defined]
    return {"class": state.qualname(cls), "fields": [f.signature() for f in declared]}


def _controller_class(spec: registry.ControllerSpec) -> type:
    """The per-robot controller class of a built-in (one robot built to see it)."""
    robots = spec.build_swarm(spec.params_type(), [Kind.P], robot_streams(0, 1))
    return type(robots[0])


def schema() -> dict[str, Any]:
    """Every built-in part's declaration, by part (``checkpoint.PARTS``) and kind."""
    from .backends.continuous import ContinuousBackend
    from .backends.grid import GridBackend
    from .faults import FaultInjector
    from .motion import MotionMeter
    from .recorder import Recorder
    from .trial import Trial

    parts: dict[str, Any] = {
        "backend continuous": _part(ContinuousBackend),
        "backend grid": _part(GridBackend),
        "broadcasts": _part(Outbox),
        "trial": _part(Trial),
        "recorder": _part(Recorder),
        "motion": _part(MotionMeter),
        "faults": _part(FaultInjector),
    }
    for name in sorted(catalogue.CONTROLLERS):
        spec = registry.get(name)
        if spec.program is not None:
            program: Any = spec.program
            parts[f"swarm {name}"] = {
                **_part(program),
                "states": list(program.STATES),
                "roles": list(program.ROLES),
            }
        if not spec.checkpoints:  # its runs refuse checkpoints (a running Webots script)
            parts[f"controllers {name}"] = "not saved: ControllerSpec.checkpoints is False"
            continue
        cls = _controller_class(spec)
        declared = getattr(cls, "CHECKPOINT_STATE", None)
        parts[f"controllers {name}"] = (
            {"class": state.qualname(cls), "fields": None}
            if declared is None
            else _part(cls, declared)
        )
        if spec.message_type is not None:
            parts[f"message {name}"] = state.message_layout(spec.message_type).describe()
    return {"format": FORMAT, "parts": parts}


def compare(committed: dict[str, Any], now: dict[str, Any]) -> str | None:
    """Why the committed schema no longer holds (None if it does), with what to do."""
    changed = sorted(
        name
        for name in set(committed.get("parts", {})) | set(now["parts"])
        if committed.get("parts", {}).get(name) != now["parts"].get(name)
    )
    if changed and committed.get("format") == now["format"]:
        return (
            f"what a checkpoint holds changed ({', '.join(changed)}) while checkpoint.FORMAT "
            f"is still {now['format']}: a checkpoint written before would be read as "
            f"something it is not. Bump checkpoint.FORMAT and regenerate with: {REGENERATE}"
        )
    if changed or committed.get("format") != now["format"]:
        return (
            f"checkpoint.FORMAT is {now['format']} and the committed schema is format "
            f"{committed.get('format')}'s: regenerate it with: {REGENERATE}"
        )
    return None


def text() -> str:
    """The schema as the committed file holds it."""
    return json.dumps(schema(), indent=1, sort_keys=True) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Print the schema, or write it (``--write PATH``)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", type=Path, help="write it here (default: print it)")
    args = ap.parse_args(argv)
    if args.write is None:
        sys.stdout.write(text())
    else:
        args.write.write_text(text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
