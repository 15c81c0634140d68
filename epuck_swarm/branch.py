"""Branches: a trial that goes on from a checkpoint with other faults, noise or length.

``run --from`` and a design's ``from`` start runs from one saved swarm state; only what does
not change the world, the swarm or the algorithm may differ (:data:`BRANCHABLE`).
"""

from __future__ import annotations

from typing import Any

from .checkpoint import Checkpoint
from .errors import ConfigError

#: What a branch (``run --from``) may change: the faults, the noise and the length.
BRANCHABLE = {
    "faults": None,  # every field
    "sensors": ("proximity_noise",),
    "physics": ("odometry_noise",),
}


def branchable(section: str, name: str) -> bool:
    """Whether a branch may change parameter ``section.name`` (:data:`BRANCHABLE`)."""
    names = BRANCHABLE.get(section, ())
    return names is None or name in names


#: The fields a branch may change, in words (for the errors that refuse the others).
BRANCHABLE_TEXT = ", ".join(
    f"{s}.*" if names is None else ", ".join(f"{s}.{n}" for n in names)
    for s, names in BRANCHABLE.items()
)


def branch_spec(ck: Checkpoint, params: dict[str, dict[str, Any]], steps: int | None) -> Any:
    """The RunSpec of a branch of ``ck`` with ``params`` and ``steps`` changed.

    Raises:
        ConfigError: naming the first field a branch may not change, or a fault that cannot
            strike any more (its step is past, or its robots were chosen at step 0).
    """
    base = ck.spec()
    for section, values in params.items():
        for name in values:
            if not branchable(section, name):
                raise ConfigError(
                    f"{section}.{name}",
                    values[name],
                    f"a field a branch may change: {BRANCHABLE_TEXT} or --steps (a branch "
                    "keeps its checkpoint's world, swarm and algorithm)",
                )
    merged = {s: dict(v) for s, v in base.params.items()}
    for section, values in params.items():
        merged.setdefault(section, {}).update(values)
    t = ck.t
    if steps is not None and steps <= t:
        raise ConfigError("--steps", steps, f"more than the checkpoint's {t} steps")
    spec = base.replace(params=merged, steps=base.steps if steps is None else steps)
    old, new = base.faults(), spec.faults()
    if new.faulty_scout_fraction != old.faulty_scout_fraction and old.active:
        raise ConfigError(
            "faults.faulty_scout_fraction",
            new.faulty_scout_fraction,
            f"{old.faulty_scout_fraction:g}, the checkpoint's (faulty scouts are chosen at step 0)",
        )
    if new.destroy_fraction > 0 and new != old and new.destroy_step <= t:
        raise ConfigError(
            "faults.destroy_step",
            new.destroy_step,
            f"a step after the checkpoint's {t} (a branch's faults strike after it starts)",
        )
    if old.destroy_fraction > 0 and old.destroy_step <= t and new != old:
        raise ConfigError(
            "faults",
            params.get("faults", {}),
            f"unchanged: the checkpoint's destruction struck at step {old.destroy_step}",
        )
    return spec
