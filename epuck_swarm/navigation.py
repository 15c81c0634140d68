"""Movement primitives shared by controllers and backends (algorithms.md §3).

The random walk and vector helpers run inside controllers (in cells and steps); the
flocking-attractor choice runs inside backends, vectorised over all robots at once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .angles import TAU, wrap
from .contract import Kind, Perception
from .seeding import UniformDraws
from .state import Field

# Enum members as module constants: ``Kind.X`` is a slow class-attribute lookup in the
# per-robot, per-step path (about 0.17 us each on Python 3.11).
_WALL = Kind.WALL


def bearing_of(vector: tuple[float, float], heading: float) -> float:
    """The body-frame bearing of a compass-frame vector, for a robot with ``heading``."""
    return wrap(math.atan2(vector[1], vector[0]) - heading)


def to_compass(bearing: float, distance: float, heading: float) -> tuple[float, float]:
    """A body-frame (bearing, distance) reading as a compass-frame vector."""
    a = heading + bearing
    return (distance * math.cos(a), distance * math.sin(a))


def vector_to(target: tuple[float, float], perception: Perception) -> tuple[float, float]:
    """The path-integration vector from the robot to ``target`` (both in its own PI frame)."""
    x, y = perception.position
    return (target[0] - x, target[1] - y)


def candidate_offsets(field_of_view: float, candidates: int) -> np.ndarray:
    """Directions tried by the flocking attractors, as offsets from the global attractor."""
    if candidates == 1:
        return np.zeros(1)
    half = field_of_view / 2.0
    if field_of_view >= TAU - 1e-9:
        half = math.pi * (candidates - 1) / candidates
    return np.linspace(-half, half, candidates)


def local_attractor(
    clarity: np.ndarray, offsets: np.ndarray, field_of_view: float, avoid_weight: float
) -> np.ndarray:
    """Index of the local attractor for each robot: the candidate with the smallest d_q.

    Args:
        clarity: ``(n_robots, n_candidates)`` kappa_q in [0, 1] (1 = obstacle touching).
        offsets: ``(n_candidates,)`` offsets from the global attractor (rad).
        field_of_view: f (rad); directness iota_q = |offset| / (f / 2).
        avoid_weight: lambda.

    Both terms are penalties (algorithms.md §10), so the minimum wins; ties go to the first
    candidate nearest the goal direction, which keeps the choice deterministic.
    """
    directness = np.abs(offsets) / max(field_of_view / 2.0, 1e-12)
    d = avoid_weight * clarity + (1.0 - avoid_weight) * np.minimum(directness, 1.0)
    order = np.argsort(np.abs(offsets), kind="stable")
    return order[np.argmin(d[:, order], axis=1)]


@dataclass
class RandomWalk:
    """The source's random walk: a uniform direction and a length uniform in (0, M).

    The direction is held in the robot's compass frame, so the walk is straight; a new leg
    starts when the length is walked or a wall is sensed ahead.

    Attributes:
        max_length: M, the longest leg (steps, i.e. cells at cruise speed).
        draw: the robot's own uniform draws (shared with the rest of its controller).
        wall_clarity: a wall reading k_j at least this high on a sensor within
            ``wall_window`` of the walking direction ends the leg ("or until a wall").
        wall_window: half-width of the window of sensors that watch for the wall (rad).
        (Both come from the controller's :class:`~epuck_swarm.controllers.walking.WalkParams`.)
    """

    max_length: float
    draw: UniformDraws
    wall_clarity: float = 0.6
    wall_window: float = math.pi / 3
    direction: float = 0.0
    remaining: float = 0.0

    @staticmethod
    def saved(attr: str = "walk") -> tuple[Field, Field]:
        """What a checkpoint saves of the walk held at ``attr``: its leg, as ``<attr>_*``.

        Its draws are its controller's (``UniformDraws.saved``).
        """
        return (
            Field(f"{attr}_direction", "float64", attr=f"{attr}.direction"),
            Field(f"{attr}_remaining", "float64", attr=f"{attr}.remaining"),
        )

    def bearing(self, perception: Perception) -> float:
        """This step's heading of the walk, as a body-frame bearing."""
        if self.remaining <= 0 or self._wall_ahead(perception):
            self.direction = TAU * self.draw()
            self.remaining = self.leg_length()
        self.remaining -= 1.0
        return wrap(self.direction - perception.heading)

    def leg_length(self) -> float:
        """A new leg's length (steps): uniform in (0, M), the source's walk.

        A walk with other legs overrides this alone (a Levy walk draws them from a power
        law); the direction, the wall rule and the draws' order stay the same.
        """
        return self.max_length * self.draw()

    def restart(self) -> None:
        """Forget the current leg (the next call draws a new one)."""
        self.remaining = 0.0

    def _wall_ahead(self, perception: Perception) -> bool:
        if _WALL not in perception.proximity_kinds:  # the common case, in one C-level scan
            return False
        ahead = wrap(self.direction - perception.heading)
        for b, k, kind in zip(
            perception.proximity_bearings,
            perception.proximity,
            perception.proximity_kinds,
            strict=True,
        ):
            if kind == _WALL and k >= self.wall_clarity and abs(wrap(b - ahead)) < self.wall_window:
                return True
        return False
