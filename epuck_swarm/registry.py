"""Controllers registered by name, and how a swarm of them is built from a seed."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .contract import Controller, Kind
from .errors import ConfigError


@dataclass(frozen=True)
class ControllerSpec:
    """A registered controller.

    Attributes:
        name: the id used on the command line and in result files.
        params_type: its frozen parameter dataclass (every field has a default).
        build_swarm: ``(params, item_types, rngs) -> list[Controller]``; ``item_types`` is each
            robot's initial item type (from tau(0)) and ``rngs`` one generator per robot.
        measures: ``(controllers) -> {name: value}``, the run totals this algorithm adds to
            every result (the honey bee's dances and recruits, say), read once at the end of
            a run from every robot's controller, destroyed ones included; None adds nothing.
    """

    name: str
    params_type: type
    build_swarm: Callable[[Any, list[Kind], list[np.random.Generator]], list[Controller]]
    measures: Callable[[Sequence[Controller]], dict[str, Any]] | None = None


_REGISTRY: dict[str, ControllerSpec] = {}


def register(spec: ControllerSpec) -> ControllerSpec:
    """Add a controller to the registry (done once, at import of its module)."""
    _REGISTRY[spec.name] = spec
    return spec


def _load_builtin() -> None:
    import controllers  # noqa: F401  (registers the built-in controllers)


def names() -> list[str]:
    """All registered controller names, sorted."""
    _load_builtin()
    return sorted(_REGISTRY)


def get(name: str, field: str = "--algorithm") -> ControllerSpec:
    """The controller registered as ``name``; a ConfigError naming ``field`` otherwise."""
    _load_builtin()
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ConfigError(field, name, ", ".join(sorted(_REGISTRY))) from None


def initial_item_types(n_robots: int, tau0: float, rng: np.random.Generator) -> list[Kind]:
    """Item types for tau(0): exactly round(tau0 * n) robots, chosen at random, forage P."""
    n_p = int(round(tau0 * n_robots))
    types = [Kind.P] * n_p + [Kind.NP] * (n_robots - n_p)
    order = rng.permutation(n_robots)
    return [types[i] for i in order]
