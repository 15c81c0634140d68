"""The naive forager (algorithms.md §4.1): no memory, no communication, no division of labour.

explore (random walk) -> on seeing an item of its type, go to it and grip it -> home to that
type's sink by its beacon -> offload -> explore. If the item is gone first, keep exploring.
Each state runs once per step: a step that changes state does not also run the new state.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from typing import Annotated

import numpy as np
from numba import njit

from epuck_swarm.contract import STOP, Action, Controller, Kind, Perception, steer
from epuck_swarm.registry import ControllerSpec
from epuck_swarm.seeding import UniformDraws
from epuck_swarm.state import columns
from epuck_swarm.statemachine import StateMachine
from epuck_swarm.swarm import Commands, Senses, SwarmProgram
from epuck_swarm.validation import at_least, check

from . import kernels, moves, saved
from .walking import WalkParams

# Enum members as module constants: ``Kind.X`` is a slow class-attribute lookup in the
# per-robot, per-step path (about 0.17 us each on Python 3.11).
_NOTHING = Kind.NOTHING

SECTION = "naive"


@dataclass(frozen=True)
class NaiveParams(WalkParams):
    """Parameters of the naive forager (and its random walk, :class:`WalkParams`).

    Attributes:
        t_load: the most steps spent driving at a seen item before the grip counts as failed;
            the robot then explores, blind to items for as many steps. Unpublished (algorithms.md
            §10) and the same rule and default as the desert ant's and the honey bee's (15: three
            times the 5 steps that cross the camera range), so that the three algorithms
            differ only in what the source says they do. Without it a naive robot that sees
            an item it cannot reach drives at it for ever.
    """

    t_load: Annotated[int, at_least(1, unit="steps")] = 15

    def __post_init__(self):
        check(self, SECTION)


class State(Enum):
    """The naive forager's states."""

    EXPLORE = "explore"
    APPROACH = "approach"
    HOME = "home"


class Naive(StateMachine):
    """One naive robot. Its item type never changes."""

    role = "forager"
    #: One robot's state in a checkpoint (``controllers.saved``).
    CHECKPOINT_STATE = saved.forager(State)

    def __init__(self, params: NaiveParams, rng: np.random.Generator, item_type: Kind):
        self.params = params
        self.item_type = item_type
        self.draw = UniformDraws(rng)  # every draw of this robot, in one stream
        self.walk = params.random_walk(self.draw)
        self._state = State.EXPLORE
        self._steps = 0  # i_state: steps in the current state, this one included
        self._blind = 0  # first explore steps that ignore items (after a failed grip)

    def act(self, p: Perception) -> Action:
        """One step of the state machine."""
        self._steps += 1
        return self._handler(self, p)

    def _switch(self, state: State, blind: int = 0) -> None:
        """The new state runs from the next step (algorithms.md §4: one state per step)."""
        self._state = state
        self._steps = 0
        self._blind = blind
        if state is State.EXPLORE:
            self.walk.restart()

    def _explore(self, p: Perception) -> Action:
        if p.carrying != _NOTHING:  # holding an item (it was never put down): take it home
            self._switch(State.HOME)
            return STOP
        walk = steer(self.walk.bearing(p))
        if self._steps > self._blind and p.nearest(self.item_type) is not None:
            self._switch(State.APPROACH)
        return walk

    def _approach(self, p: Perception) -> Action:
        if p.carrying != _NOTHING:  # last step's grip took
            self._switch(State.HOME)
            return STOP
        if self.item_type in p.loadable:
            return moves.grip(self.item_type)
        drive = moves.approach(p, self.item_type)
        if drive is None:  # gone: another robot took it
            self._switch(State.EXPLORE)
            return STOP
        if self._steps > self.params.t_load:  # out of reach: the grip failed
            self._switch(State.EXPLORE, blind=self.params.t_load)
            return STOP
        return drive

    def _home(self, p: Perception) -> Action:
        if p.carrying == _NOTHING:  # offloaded last step
            self._switch(State.EXPLORE)
            return STOP
        beacon = p.beacon(p.carrying)
        if beacon.at_sink:
            return moves.offload()
        return steer(beacon.bearing)


_STATES = {State.EXPLORE: Naive._explore, State.APPROACH: Naive._approach, State.HOME: Naive._home}
Naive.bind_handlers(_STATES)


def build_swarm(
    params: NaiveParams, item_types: list[Kind], rngs: list[np.random.Generator]
) -> list[Controller]:
    """A naive swarm: every robot explores from the start."""
    return [Naive(params, rng, kind) for kind, rng in zip(item_types, rngs, strict=True)]


_EXPLORE, _APPROACH, _HOME = 0, 1, 2  # the codes of NaiveProgram.STATES


@njit(cache=True, nogil=True)
def _decide(
    state,
    item_type,
    steps,
    blind,
    w_dir,
    w_left,
    alive,
    t_load,
    walk_max,
    clarity,
    window,
    prox,
    prox_kind,
    bearings,
    cam_kind,
    cam_bearing,
    cam_distance,
    cam_count,
    loadable,
    beacons,
    carrying,
    heading,
    buf,
    pos,
    c_heading,
    c_avoid,
    c_grip,
    c_release,
    c_target,
):  # pragma: no cover
    """:class:`Naive`'s step for every robot (``kernels`` has each move's Python twin)."""
    for i in range(state.shape[0]):
        if not alive[i]:
            continue
        steps[i] += 1
        st = state[i]
        kind = item_type[i]
        if st == _EXPLORE:
            if carrying[i] != 0:  # holding an item: take it home
                state[i], steps[i], blind[i] = _HOME, 0, 0
                continue
            b = kernels.walk_bearing(
                i,
                w_dir,
                w_left,
                walk_max,
                clarity,
                window,
                heading,
                prox,
                prox_kind,
                bearings,
                buf,
                pos,
            )
            kernels.steer(c_heading, c_avoid, c_target, i, b)
            if steps[i] > blind[i] and kernels.nearest(cam_kind, cam_count, i, kind) >= 0:
                state[i], steps[i], blind[i] = _APPROACH, 0, 0
        elif st == _APPROACH:
            if carrying[i] != 0:  # last step's grip took
                state[i], steps[i], blind[i] = _HOME, 0, 0
                continue
            if loadable[i, kind - 1]:
                c_grip[i] = kind
                continue
            q = kernels.nearest(cam_kind, cam_count, i, kind)
            if q < 0:  # gone: another robot took it
                state[i], steps[i], blind[i] = _EXPLORE, 0, 0
                w_left[i] = 0.0
                continue
            if steps[i] > t_load:  # out of reach: the grip failed
                state[i], steps[i], blind[i] = _EXPLORE, 0, t_load
                w_left[i] = 0.0
                continue
            kernels.drive_at(c_heading, c_avoid, c_target, i, cam_bearing[i, q], cam_distance[i, q])
        else:
            load = carrying[i]
            if load == 0:  # offloaded last step
                state[i], steps[i], blind[i] = _EXPLORE, 0, 0
                w_left[i] = 0.0
                continue
            if beacons[i, load - 1, 2] > 0.5:
                c_release[i] = True
            else:
                kernels.steer(c_heading, c_avoid, c_target, i, beacons[i, load - 1, 0])


class NaiveProgram(SwarmProgram):
    """The naive swarm on the swarm path: :class:`Naive`'s state as columns."""

    STATES = tuple(s.value for s in State)
    ROLES = (Naive.role,)
    DRAWS_PER_STEP = 2  # a walk leg
    CHECKPOINT_STATE = (
        *SwarmProgram.CHECKPOINT_STATE,
        *columns("int64", "steps", "blind"),
        *columns("float64", "walk_direction", "walk_remaining"),
    )

    def __init__(
        self, params: NaiveParams, item_types: list[Kind], rngs: list[np.random.Generator]
    ):
        super().__init__(item_types, rngs)
        self.params = params
        n = self.n
        self.steps = np.zeros(n, dtype=np.int64)
        self.blind = np.zeros(n, dtype=np.int64)
        self.walk_direction = np.zeros(n)
        self.walk_remaining = np.zeros(n)

    def decide(self, s: Senses) -> Commands:
        """Every robot's step (:func:`_decide`)."""
        prm = self.params
        c = Commands(self.n)
        _decide(
            self.state, self.item_type, self.steps, self.blind, self.walk_direction,
            self.walk_remaining, s.alive, prm.t_load, prm.walk_max_length,
            prm.walk_wall_clarity, prm.walk_wall_window, s.proximity, s.proximity_kinds,
            s.bearings, s.cam_kind, s.cam_bearing, s.cam_distance, s.cam_count, s.loadable,
            s.beacons, s.carrying, s.heading, self.draws.buffer, self.draws.pos, c.heading,
            c.avoid, c.grip, c.release, c.target,
        )  # fmt: skip
        return c


SPEC = ControllerSpec(
    SECTION,
    NaiveParams,
    build_swarm,
    states=tuple(s.value for s in State),
    roles=(Naive.role,),
    program=NaiveProgram,
)
