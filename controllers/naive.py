"""The naive forager (SPEC 4.1): no memory, no communication, no division of labour.

explore (random walk) -> on seeing an item of its type, go to it and grip it -> home to that
type's sink by its beacon -> offload -> explore. If the item is gone first, keep exploring.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np

from epuck_swarm.contract import Action, Kind, Perception, drive_at, steer
from epuck_swarm.navigation import RandomWalk
from epuck_swarm.registry import ControllerSpec, register
from epuck_swarm.seeding import UniformDraws
from epuck_swarm.statemachine import StateMachine

# Enum members as module constants: ``Kind.X`` is a slow class-attribute lookup in the
# per-robot, per-step path (about 0.17 us each on Python 3.11).
_NOTHING = Kind.NOTHING


@dataclass(frozen=True)
class NaiveParams:
    """Parameters of the naive forager.

    Attributes:
        walk_max_length: M, the longest random-walk leg (steps). Unpublished; 10 cells,
            calibrated on the grid: the one value found that brings scenario B to the
            published finals (naive 0.37, honey bee 0.94, desert ant 0.92 over 8 runs;
            docs/calibration.md). The same M for every algorithm, as in the source.
    """

    walk_max_length: float = 10.0


class State(Enum):
    """The naive forager's states."""

    EXPLORE = "explore"
    APPROACH = "approach"
    HOME = "home"


class Naive(StateMachine):
    """One naive robot. Its item type never changes."""

    role = "forager"

    def __init__(self, params: NaiveParams, rng: np.random.Generator, item_type: Kind):
        self.params = params
        self.item_type = item_type
        self.draw = UniformDraws(rng)  # every draw of this robot, in one stream
        self.walk = RandomWalk(params.walk_max_length, self.draw)
        self._enter(State.EXPLORE)

    def _enter(self, state: State) -> None:
        self._state = state

    def act(self, p: Perception) -> Action:
        """One step of the state machine."""
        if p.carrying != _NOTHING and self._state is not State.HOME:
            self._enter(State.HOME)
        return self._handler(self, p)

    def _explore(self, p: Perception) -> Action:
        if p.nearest(self.item_type) is not None:
            self._enter(State.APPROACH)
            return self._approach(p)
        return steer(self.walk.bearing(p))

    def _approach(self, p: Perception) -> Action:
        if self.item_type in p.loadable:
            return Action(None, grip=self.item_type)
        target = p.nearest(self.item_type)
        if target is None:  # gone: another robot took it
            self._enter(State.EXPLORE)
            self.walk.restart()
            return self._explore(p)
        return drive_at(target.bearing, target.distance)

    def _home(self, p: Perception) -> Action:
        if p.carrying == _NOTHING:  # offloaded last step
            self._enter(State.EXPLORE)
            self.walk.restart()
            return self._explore(p)
        beacon = p.beacon(p.carrying)
        if beacon.at_sink:
            return Action(None, release=True)
        return steer(beacon.bearing)


_STATES = {State.EXPLORE: Naive._explore, State.APPROACH: Naive._approach, State.HOME: Naive._home}
Naive.bind_handlers(_STATES)


def build_swarm(params: NaiveParams, item_types: list[Kind],
                rngs: list[np.random.Generator]) -> list[Naive]:
    """A naive swarm: every robot explores from the start."""
    return [Naive(params, rng, kind) for kind, rng in zip(item_types, rngs, strict=True)]


SPEC = register(ControllerSpec("naive", NaiveParams, build_swarm))
