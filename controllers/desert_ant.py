"""The desert-ant forager (SPEC 4.2): site fidelity through path integration, no communication.

After Hecker et al.'s desert-ant model: explore by random walk -> load an item of its type and
memorise the PI vector omega (the site) -> home to that type's sink -> offload -> locate: follow
omega back to the site; an item of its type seen there -> load, otherwise -> explore. The item
type never changes and no robot talks to another.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np

from epuck_swarm.contract import Action, Kind, Perception, steer
from epuck_swarm.navigation import RandomWalk
from epuck_swarm.registry import ControllerSpec, register
from epuck_swarm.seeding import UniformDraws
from epuck_swarm.statemachine import StateMachine

from . import checks, moves

# Enum members as module constants: ``Kind.X`` is a slow class-attribute lookup in the
# per-robot, per-step path (about 0.17 us each on Python 3.11).
_NOTHING = Kind.NOTHING

SECTION = "desert_ant"


@dataclass(frozen=True)
class DesertAntParams:
    """Parameters of the desert ant (all unpublished in the source; SPEC 10).

    The avoidance field of view f is an engine parameter (``navigation.field_of_view``),
    shared by every algorithm, so it is not repeated here.

    Attributes:
        walk_max_length: M, the longest random-walk leg (steps = cells at cruise speed). 10,
            the naive forager's value (calibrated on scenario B, docs/calibration.md), so the
            two differ only in their memory.
        arrival_radius: the PI vector counts as exhausted (the robot is at its site) within
            this distance of omega (cells). 1.5: wider than the e-puck's turning circle at
            cruise speed (about 1.3 cells), so a robot cannot orbit the point, and far inside
            the 5-cell camera range, so the site's items are in view on arrival.
        t_load: the most steps spent driving to a seen item before the grip counts as failed;
            the robot then explores, ignoring items for as many steps again. 15: the camera
            range of 5 cells is crossed in 5 steps, three times that allows for turning and
            small detours; an item seen through a gap it cannot pass would otherwise hold the
            robot for ever.
        t_forage: the most steps spent in locate before the robot gives up reaching its site
            and behaves as if it had arrived (looks for an item there, else explores). 1000:
            longer than the straight walk to the farthest cell of the largest arena
            (500 x sqrt 2 = 707 cells), so it only ends walks that are blocked.
    """

    walk_max_length: float = 10.0
    arrival_radius: float = 1.5
    t_load: int = 15
    t_forage: int = 1000

    def __post_init__(self):
        checks.positive(SECTION, self, "walk_max_length", "arrival_radius")
        checks.steps(SECTION, self, "t_load", "t_forage")


class State(Enum):
    """The desert ant's states (SPEC 4.2 steps 1-5)."""

    EXPLORE = "explore"
    LOAD = "load"
    HOME = "home"
    OFFLOAD = "offload"
    LOCATE = "locate"


class DesertAnt(StateMachine):
    """One desert-ant robot. Its item type never changes.

    Attributes:
        item_type: varsigma, the item type it forages.
        site: omega, its PI position when it last gripped an item (None before the first).
    """

    role = "forager"

    def __init__(self, params: DesertAntParams, rng: np.random.Generator, item_type: Kind):
        self.params = params
        self.item_type = item_type
        self.draw = UniformDraws(rng)  # every draw of this robot, in one stream
        self.walk = RandomWalk(params.walk_max_length, self.draw)
        self.site: tuple[float, float] | None = None
        self._state = State.EXPLORE
        self._steps = 0  # i_state: steps in the current state, this one included
        self._blind = 0  # first explore steps that ignore items (after a failed grip)

    def act(self, p: Perception) -> Action:
        """One step of the state machine."""
        self._steps += 1
        return self._handler(self, p)

    def _enter(self, state: State, p: Perception, blind: int = 0) -> Action:
        """Switch state and run the new state's first step at once (no idle step).

        ``blind``: explore's first steps that ignore items, so that a robot walks away from
        an item it could not reach instead of driving at it again at once.
        """
        self._state = state
        self._steps = 1
        self._blind = blind
        if state is State.EXPLORE:
            self.walk.restart()
        return _STATES[state](self, p)

    def _explore(self, p: Perception) -> Action:
        if self._steps > self._blind and p.nearest(self.item_type) is not None:
            return self._enter(State.LOAD, p)
        return steer(self.walk.bearing(p))

    def _load(self, p: Perception) -> Action:
        if p.carrying != _NOTHING:  # last step's grip took
            return self._enter(State.HOME, p)
        if self.item_type in p.loadable:
            self.site = p.position  # omega: the current PI vector
            return moves.grip(self.item_type)
        drive = moves.approach(p, self.item_type)
        if drive is None:  # the item is gone (another robot took it)
            return self._enter(State.EXPLORE, p)
        if self._steps > self.params.t_load:  # out of reach: the grip failed
            return self._enter(State.EXPLORE, p, blind=self.params.t_load)
        return drive

    def _home(self, p: Perception) -> Action:
        if p.carrying == _NOTHING:  # nothing to bring (lost on the way): back to the site
            return self._enter(State.LOCATE, p)
        if p.beacon(p.carrying).at_sink:
            return self._enter(State.OFFLOAD, p)
        return moves.home(p, p.carrying)

    def _offload(self, p: Perception) -> Action:
        if p.carrying == _NOTHING:  # delivered
            return self._enter(State.LOCATE, p)
        if self._steps > 1:  # the release was refused: not at the right sink after all
            return self._enter(State.HOME, p)
        return moves.offload()

    def _locate(self, p: Perception) -> Action:
        if self.site is None:  # no site known yet
            return self._enter(State.EXPLORE, p)
        arrived = moves.distance_to(self.site, p) <= self.params.arrival_radius
        if arrived or self._steps > self.params.t_forage:
            if p.nearest(self.item_type) is not None:
                return self._enter(State.LOAD, p)
            return self._enter(State.EXPLORE, p)
        return moves.towards(self.site, p)


_STATES = {
    State.EXPLORE: DesertAnt._explore,
    State.LOAD: DesertAnt._load,
    State.HOME: DesertAnt._home,
    State.OFFLOAD: DesertAnt._offload,
    State.LOCATE: DesertAnt._locate,
}
DesertAnt.bind_handlers(_STATES)


def build_swarm(params: DesertAntParams, item_types: list[Kind],
                rngs: list[np.random.Generator]) -> list[DesertAnt]:
    """A desert-ant swarm: every robot explores from next to the sinks."""
    return [DesertAnt(params, rng, kind) for kind, rng in zip(item_types, rngs, strict=True)]


SPEC = register(ControllerSpec(SECTION, DesertAntParams, build_swarm))
