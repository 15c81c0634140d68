"""What the built-in per-robot controllers save in a checkpoint (``epuck_swarm.state``).

Each declares one robot's fields in ``CHECKPOINT_STATE``, named as its swarm program's
columns are: the state machine's state, the item type, the step counters, the random walks
and the robot's draws (its generator and the block of draws it has not used yet). Values
that are not plain attributes (a site that may be None, the nest's dict) go through the
class's ``checkpoint_state`` and ``restore_state``, with :func:`site_values` and
:func:`site_of`.
"""

from __future__ import annotations

from enum import Enum
from typing import Any

from epuck_swarm.contract import Kind
from epuck_swarm.navigation import RandomWalk
from epuck_swarm.seeding import UniformDraws
from epuck_swarm.state import Field

#: A site, omega, that is None until the robot knows one.
SITE = (Field("site", "float64", (2,)), Field("has_site", "bool"))


def forager(states: type[Enum]) -> tuple[Field, ...]:
    """What every built-in forager saves: state, item type, counters, its walk and draws."""
    return (
        Field("state", "int64", enum=states, attr="_state"),
        Field("item_type", "int64", enum=Kind),
        Field("steps", "int64", attr="_steps"),
        Field("blind", "int64", attr="_blind"),
        *RandomWalk.saved("walk"),
        *UniformDraws.saved("draw"),
    )


def site_values(site: tuple[float, float] | None) -> dict[str, Any]:
    """The :data:`SITE` fields of a site or None."""
    return {"site": (0.0, 0.0) if site is None else site, "has_site": site is not None}


def site_of(saved: dict[str, Any]) -> tuple[float, float] | None:
    """The site the :data:`SITE` fields hold."""
    x, y = saved["site"]
    return (float(x), float(y)) if saved["has_site"] else None
