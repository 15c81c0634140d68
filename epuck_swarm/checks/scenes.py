"""What the conformance scenes are built from: hand-built worlds, placement, failures.

A scene is a 20 x 20 world with items where given and robots put on cell centres with
headings that are multiples of 45 degrees, so that a grid can hold the same scene as a
continuous world.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from ..backends import Backend
from ..config import Engine
from ..contract import Kind
from ..world import World, sink_width

#: The two contract bodies a backend can claim ("Backends:" in ``contract.py``).
BODIES = ("grid", "continuous")
SIZE = 20
ENGINE = Engine()
#: The P sink's first column: on the row above the sinks, in its delivery zone and not the
#: NP sink's (which starts ``sink_width`` columns to the east).
SINK_X = SIZE // 2 - sink_width(SIZE)
#: A pose in the placement protocol: centre x, y (cells) and heading (rad).
Pose = tuple[float, float, float]


class ConformanceError(AssertionError):
    """A backend or a controller broke the contract in a named conformance check.

    The message names the check (scene), the body or backend it ran on, what was observed
    and what the contract says.

    Attributes:
        check: the scene's or controller check's name.
        where: the body (``grid``, ``continuous``) or ``controller on backend``.
        detail: what was observed against what was expected.
        contract: the contract's rule, with where it is written.
    """

    def __init__(self, check: str, where: str, detail: str, contract: str):
        self.check, self.where, self.detail, self.contract = check, where, detail, contract
        super().__init__(
            f"conformance check {check!r} failed ({where}): {detail}\n  contract: {contract}"
        )


class BackendFactory(Protocol):
    """Builds a backend for a hand-built scene: ``factory(world, engine, n_robots, seed)``.

    ``GridBackend`` and ``ContinuousBackend`` are factories as they are. The backend built
    must implement :class:`~epuck_swarm.backends.Backend` and be placeable
    (:func:`place_robots`).
    """

    def __call__(self, world: World, engine: Engine, n_robots: int, seed: int) -> Backend:
        """A backend with ``n_robots`` robots anywhere in ``world``; the scene places them."""
        ...


def place_robots(backend: Any, poses: Sequence[Pose]) -> None:
    """Put every robot of ``backend`` at its pose, at rest, its path integration reset there.

    The placement protocol: a backend offers ``place_robots(poses)``, ``poses`` one
    ``(x, y, heading)`` per robot, x and y its centre in cells, the heading in radians (the
    scenes use cell centres and multiples of 45 degrees only), or ``place_robot(i, x, y,
    heading)`` in the same units, called once per robot in order. The grid offers the first
    (its robots cannot share a cell, even while being placed), the continuous backend the
    second.

    Raises:
        TypeError: the backend offers neither.
    """
    place = getattr(backend, "place_robots", None)
    if place is not None:
        place(list(poses))
        return
    place_one = getattr(backend, "place_robot", None)
    if place_one is None:
        raise TypeError(
            f"{type(backend).__name__} cannot be placed: a backend under the conformance "
            "checks offers place_robots(poses), poses one (x, y, heading) per robot in cells "
            "and radians, or place_robot(i, x, y, heading)"
        )
    for i, (x, y, heading) in enumerate(poses):
        place_one(i, x, y, heading)


def hand_world(items: dict[tuple[int, int], Kind] | None = None) -> World:
    """A ``SIZE`` world with the nest's sinks and items only at ``items`` ({(x, y): kind})."""
    from ..testing import hand_world as world_of

    return world_of(SIZE, items)


@dataclass
class Bench:
    """One scene being run on one backend: builds its worlds and reports its failures.

    Attributes:
        factory: what builds the backend.
        body: the contract body the backend claims, ``grid`` or ``continuous``.
        scene: the scene's name.
        contract: what the contract says the scene shows.
        variant: which of the scene's cases runs now (named in a failure).
        world: the last world built.
    """

    factory: BackendFactory
    body: str
    scene: str
    contract: str
    variant: str = ""
    world: World | None = None

    @property
    def grid(self) -> bool:
        """Whether the backend claims the grid's body."""
        return self.body == "grid"

    def build(
        self,
        robots: Sequence[tuple[int, int, int]],
        items: dict[tuple[int, int], Kind] | None = None,
        engine: Engine = ENGINE,
    ) -> Backend:
        """A backend with robots at ``[(x, y, q), ...]``: cell (x, y), heading q x 45 deg."""
        self.world = hand_world(items)
        backend = self.factory(self.world, engine, len(robots), 0)
        poses = [
            (x + 0.5, y + 0.5, math.remainder(q * math.pi / 4, 2 * math.pi)) for x, y, q in robots
        ]
        place_robots(backend, poses)
        return backend

    def fail(self, detail: str) -> ConformanceError:
        """The error for this scene (and variant) with ``detail``."""
        name = f"{self.scene}[{self.variant}]" if self.variant else self.scene
        return ConformanceError(name, f"{self.body} body", detail, self.contract)

    def expect(self, ok: object, detail: str | Callable[[], str]) -> None:
        """Fail with ``detail`` (a string or a function making it) unless ``ok``."""
        if not ok:
            raise self.fail(detail() if callable(detail) else detail)

    def close(self, what: str, actual: float, expected: float, tol: float = 1e-9) -> None:
        """Fail unless ``actual`` is within ``tol`` of ``expected``."""
        if not abs(actual - expected) <= tol:
            raise self.fail(f"{what} is {actual!r}, expected {expected!r} (within {tol:g})")
