"""Hand-made perceptions, scenes and swarms for a controller's own unit tests.

A controller is a pure decision-maker, so most of its tests need no world at all: build the
:class:`~epuck_swarm.contract.Perception` a robot would have, call ``act`` and look at the
:class:`~epuck_swarm.contract.Action`::

    from epuck_swarm.contract import Kind
    from epuck_swarm.testing import perceive, seen, swarm

    (robot,) = swarm("naive", 1, item_types=[Kind.P])
    action = robot.act(perceive(camera=[seen(Kind.P, bearing=0.5)]))

Where a decision depends on the body (what a sensor reads beside a wall, whether a grip
succeeds), :func:`scene` builds a real trial on a hand-made world with the robots where the
test puts them, on either backend. Every helper draws from generators seeded by the test,
never from numpy's global state.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from . import registry
from .contract import (
    PROXIMITY_BEARINGS,
    Action,
    Beacon,
    Controller,
    Detection,
    Kind,
    Message,
    Perception,
)
from .registry import ControllerSpec
from .seeding import robot_streams
from .world import World, nest_layout

__all__ = [
    "FAR_SINK",
    "feed",
    "hand_world",
    "heard",
    "perceive",
    "rng",
    "scene",
    "seen",
    "sink",
    "swarm",
]

#: Where the sinks are when a test does not say: straight behind the robot, far away.
FAR_SINK = Beacon(bearing=math.pi, distance=20.0, at_sink=False)


def sink(bearing: float = math.pi, distance: float = 20.0, here: bool = False) -> Beacon:
    """A sink beacon's reading (bearing in rad from the heading, distance in cells).

    ``here`` puts the robot in that sink's delivery zone (half a cell away).
    """
    return Beacon(bearing=bearing, distance=0.5 if here else distance, at_sink=here)


def seen(kind: Kind, bearing: float = 0.0, distance: float = 3.0) -> Detection:
    """A camera detection of ``kind`` (P, NP or ROBOT) at a bearing (rad) and distance (cells)."""
    return Detection(kind=kind, bearing=bearing, distance=distance)


def heard(payload: Any, bearing: float = 0.0, distance: float = 2.0) -> Message:
    """A broadcast heard this step from a sender at (bearing rad, distance cells)."""
    return Message(payload, bearing, distance)


def perceive(
    *,
    camera: Iterable[Detection] = (),
    loadable: Iterable[Kind] = (),
    carrying: Kind = Kind.NOTHING,
    position: tuple[float, float] = (0.0, 0.0),
    heading: float = 0.0,
    sink_p: Beacon = FAR_SINK,
    sink_np: Beacon = FAR_SINK,
    proximity: Sequence[float] | None = None,
    proximity_kinds: Sequence[Kind] | None = None,
    messages: Iterable[Message] = (),
    proximity_raw: Sequence[float] | None = None,
    proximity_bearings: Sequence[float] = PROXIMITY_BEARINGS,
) -> Perception:
    """A Perception with quiet defaults: nothing seen, nothing near, far from both sinks.

    Args:
        camera: detections, nearest first (:func:`seen`).
        loadable: the item kinds the gripper could take now.
        carrying: the carried item's kind.
        position: the path-integration estimate (cells, the robot's compass frame).
        heading: the path-integration heading (rad).
        sink_p: the P sink's beacon (:func:`sink`).
        sink_np: the NP sink's beacon.
        proximity: the 8 readings k_j in [0, 1] in the order of ``proximity_bearings``.
        proximity_kinds: what each distance sensor sees (``Kind.NOTHING`` by default).
        messages: broadcasts heard (:func:`heard`).
        proximity_raw: the readings in the sensor's own units (default: ``proximity``).
        proximity_bearings: the sensors' bearings (rad from the heading).
    """
    n = len(proximity_bearings)
    prox = tuple(proximity) if proximity is not None else (0.0,) * n
    return Perception(
        proximity=prox,
        proximity_kinds=tuple(proximity_kinds)
        if proximity_kinds is not None
        else (Kind.NOTHING,) * n,
        camera=tuple(camera),
        loadable=frozenset(loadable),
        sink_p=sink_p,
        sink_np=sink_np,
        carrying=carrying,
        position=position,
        heading=heading,
        messages=tuple(messages),
        proximity_raw=tuple(proximity_raw) if proximity_raw is not None else prox,
        proximity_bearings=tuple(proximity_bearings),
    )


def rng(seed: int = 0) -> np.random.Generator:
    """A seeded generator for a controller built by hand."""
    return np.random.default_rng(seed)


def feed(robot: Controller, perception: Perception, steps: int) -> Action | None:
    """Give ``robot`` the same perception ``steps`` times; its last action."""
    action = None
    for _ in range(steps):
        action = robot.act(perception)
    return action


def _spec(controller: ControllerSpec | str) -> ControllerSpec:
    if isinstance(controller, ControllerSpec):
        return controller
    return registry.resolve(controller)


def swarm(
    controller: ControllerSpec | str,
    n: int = 1,
    *,
    params: Mapping[str, Any] | None = None,
    item_types: Sequence[Kind] | None = None,
    seed: int = 0,
) -> list[Controller]:
    """``n`` robots' controllers, built as a trial builds them, without a world.

    Args:
        controller: a name, a ``--controller`` reference (``FILE.py``, ``module:attr``) or
            a ``ControllerSpec``.
        n: how many robots.
        params: parameter overrides by field name, validated as ``--param`` values are.
        item_types: each robot's initial item type (default: all ``Kind.P``).
        seed: the trial seed the robots' generators derive from, as in a run.
    """
    from .config import replace_fields

    spec = _spec(controller)
    values = replace_fields(spec.params_type(), spec.name, dict(params or {}))
    kinds = list(item_types) if item_types is not None else [Kind.P] * n
    if len(kinds) != n:
        raise ValueError(f"item_types has {len(kinds)} entries for {n} robots")
    return spec.build_swarm(values, kinds, robot_streams(seed, n))


def hand_world(size: int = 20, items: Mapping[tuple[int, int], Kind] | None = None) -> World:
    """A ``size`` x ``size`` world with the nest's two sinks and items only at ``items``.

    Args:
        size: Lambda, the arena side (cells).
        items: ``{(x, y): Kind.P or Kind.NP}``, cells from the south-west corner.
    """
    grid = np.zeros((size, size), dtype=np.int8)
    for (x, y), kind in (items or {}).items():
        grid[x, y] = int(kind)
    sinks, start = nest_layout(size)
    start = start[grid[start[:, 0], start[:, 1]] == 0]
    return World(items=grid, sinks=sinks, start_cells=start)


def scene(
    controller: ControllerSpec | str,
    robots: Sequence[tuple[float, float, float]],
    *,
    items: Mapping[tuple[int, int], Kind] | None = None,
    size: int = 20,
    backend: str = "grid",
    item_types: Sequence[Kind] | None = None,
    seed: int = 0,
    steps: int = 100,
    params: Mapping[str, Mapping[str, Any]] | None = None,
) -> Any:
    """A real trial on a hand-made world, its robots placed where the test says.

    Step it with ``trial.step()``; ``trial.controllers``, ``trial.actions`` and
    ``trial.robots()`` show what happened.

    Args:
        controller: a name, a ``--controller`` reference or a ``ControllerSpec`` (registered
            for the trial's lifetime if it is not).
        robots: one ``(x, y, heading)`` per robot: its centre in cells, its heading in rad
            (on the grid, cell centres and multiples of 45 degrees).
        items: the world's items, ``{(x, y): kind}`` (:func:`hand_world`).
        size: the arena side (cells).
        backend: ``grid`` or ``continuous``.
        item_types: each robot's initial item type (default: all ``Kind.P``).
        seed: the trial's seed.
        steps: the trial's length, if it is run with ``trial.run()``.
        params: parameter overrides by section (``{"naive": {"t_load": 5}}``), as a run's.

    Returns:
        The :class:`~epuck_swarm.trial.Trial`.
    """
    from .checks.scenes import place_robots
    from .runspec import RunSpec
    from .trial import Trial

    spec = _spec(controller)
    if spec.name not in registry.names():
        registry.register(spec)
    run = RunSpec(
        algorithm=spec.name,
        backend=backend,
        size=size,
        steps=steps,
        record_every=max(1, steps),
        params={k: dict(v) for k, v in (params or {}).items()},
    )
    world = hand_world(size, items)
    trial = Trial.build(run, seed, world=world, n_robots=len(robots))
    kinds = list(item_types) if item_types is not None else [Kind.P] * len(robots)
    trial.controllers = spec.build_swarm(
        run.controller_params(), kinds, robot_streams(seed, len(robots))
    )
    place_robots(trial.backend, list(robots))
    return trial
