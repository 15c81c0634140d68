"""A Levy-walk forager: an epuck-swarm controller installed as a plugin.

Each robot forages one item type, as the naive forager does, but searches by a Levy walk:
straight legs in uniform directions whose lengths follow a power law, p(l) ~ l^-mu for l in
[min_leg, max_leg] cells. Most legs are short, a few are very long, so a robot mixes local
search with relocations across the arena instead of diffusing around its start. For sparse
targets that can be found again, mu near 2 maximises the targets found per distance walked
(Viswanathan et al. 1999, Nature 401: 911-914); the thesis's random walk draws lengths
uniformly in (0, M).

explore (Levy walk) -> approach an item of its type that it sees -> grip -> home to that
type's sink by its beacon -> offload -> explore. A leg also ends at a wall, as the built-in
walk's do.

The package declares the controller under the entry-point group ``epuck_swarm.controllers``
(its pyproject.toml), so once installed ``epuck-swarm run --algorithm levy`` finds it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from typing import Annotated

import numpy as np
from epuck_swarm.controllers import moves

from epuck_swarm.contract import STOP, Action, Controller, Kind, Perception, steer
from epuck_swarm.errors import ConfigError
from epuck_swarm.navigation import RandomWalk
from epuck_swarm.registry import ControllerSpec
from epuck_swarm.seeding import UniformDraws
from epuck_swarm.state import Field
from epuck_swarm.statemachine import StateMachine
from epuck_swarm.validation import above, at_least, between, check

SECTION = "levy"


@dataclass(frozen=True)
class LevyParams:
    """The Levy walk's law and the forager's patience.

    Attributes:
        mu: the power law's exponent (p(l) ~ l^-mu). 2: the optimum for sparse targets
            found again (Viswanathan et al. 1999); near 1 the walk is almost ballistic, at
            3 and above almost Brownian.
        min_leg: the shortest leg (cells). 1: one cell, an e-puck's diameter, the step of
            the source's grid.
        max_leg: the longest leg (cells). 50: the side of the default arena, the longest
            straight leg that can fit in it.
        wall_clarity: a leg ends when a distance sensor watching the walking direction
            reads a wall at k_j of at least this. 0.6, as the built-in walk's
            (``walk_wall_clarity``).
        wall_window: the sensors within this angle of the walking direction watch for the
            wall (rad). pi/3, as the built-in walk's (``walk_wall_window``).
        t_load: the most steps spent driving at a seen item before the grip counts as
            failed (steps). 15, as the built-in foragers have it.
    """

    mu: Annotated[float, between(1, 3, low_open=True)] = 2.0
    min_leg: Annotated[float, above(0, unit="cells")] = 1.0
    max_leg: Annotated[float, above(0, unit="cells")] = 50.0
    wall_clarity: Annotated[float, between(0, 1)] = 0.6
    wall_window: Annotated[float, above(0, high=math.pi, unit="radians")] = math.pi / 3
    t_load: Annotated[int, at_least(1, unit="steps")] = 15

    def __post_init__(self):
        check(self, SECTION)
        if self.max_leg <= self.min_leg:
            raise ConfigError(
                f"{SECTION}.max_leg", self.max_leg, f"a length above min_leg ({self.min_leg:g})"
            )


@dataclass
class LevyWalk(RandomWalk):
    """The built-in random walk with power-law legs (inverse-transform sampling).

    Attributes:
        mu: the exponent of p(l) ~ l^-mu.
        min_leg: the shortest leg (cells).
    """

    mu: float = 2.0
    min_leg: float = 1.0

    def leg_length(self) -> float:
        """A leg's length drawn from the power law truncated to [min_leg, max_length]."""
        a = 1.0 - self.mu
        lo, hi = self.min_leg**a, self.max_length**a
        return (lo + self.draw() * (hi - lo)) ** (1.0 / a)


class State(Enum):
    """The forager's states; the values are what observers and results name."""

    EXPLORE = "explore"
    APPROACH = "approach"
    HOME = "home"


class LevyForager(StateMachine):
    """One robot: it forages its initial item type for the whole run."""

    role = "forager"
    #: What a checkpoint saves of each robot (epuck-swarm's docs/checkpoints.md): its state,
    #: its steps in it, its walk's leg and its draws; the rest comes from its parameters.
    CHECKPOINT_STATE = (
        Field("state", "int64", enum=State, attr="_state"),
        Field("steps", "int64", attr="_steps"),
        *RandomWalk.saved("walk"),
        *UniformDraws.saved("walk.draw"),
    )

    def __init__(self, params: LevyParams, rng: np.random.Generator, item_type: Kind):
        self.params = params
        self.item_type = item_type
        self.walk = LevyWalk(
            params.max_leg,
            UniformDraws(rng),
            wall_clarity=params.wall_clarity,
            wall_window=params.wall_window,
            mu=params.mu,
            min_leg=params.min_leg,
        )
        self._state = State.EXPLORE
        self._steps = 0

    def act(self, p: Perception) -> Action:
        """One step of the state machine."""
        self._steps += 1
        return self._handler(self, p)

    def _switch(self, state: State) -> Action:
        self._state = state
        self._steps = 0
        if state is State.EXPLORE:
            self.walk.restart()
        return STOP

    def _explore(self, p: Perception) -> Action:
        if p.nearest(self.item_type) is not None:
            return self._switch(State.APPROACH)
        return steer(self.walk.bearing(p))

    def _approach(self, p: Perception) -> Action:
        if p.carrying != Kind.NOTHING:
            return self._switch(State.HOME)
        if self.item_type in p.loadable:
            return moves.grip(self.item_type)
        drive = moves.approach(p, self.item_type)
        if drive is None or self._steps > self.params.t_load:
            return self._switch(State.EXPLORE)
        return drive

    def _home(self, p: Perception) -> Action:
        if p.carrying == Kind.NOTHING:
            return self._switch(State.EXPLORE)
        if p.beacon(p.carrying).at_sink:
            return moves.offload()
        return moves.home(p, p.carrying)


LevyForager.bind_handlers(
    {
        State.EXPLORE: LevyForager._explore,
        State.APPROACH: LevyForager._approach,
        State.HOME: LevyForager._home,
    }
)


def build_swarm(
    params: LevyParams, item_types: list[Kind], rngs: list[np.random.Generator]
) -> list[Controller]:
    """A swarm of Levy foragers, each on its own generator."""
    return [LevyForager(params, rng, kind) for kind, rng in zip(item_types, rngs, strict=True)]


SPEC = ControllerSpec(
    SECTION,
    LevyParams,
    build_swarm,
    states=tuple(s.value for s in State),
    roles=(LevyForager.role,),
)
