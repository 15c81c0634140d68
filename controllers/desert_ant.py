"""The desert-ant forager (algorithms.md §4.2): site fidelity by path integration, no messages.

After Hecker et al.'s desert-ant model: explore by random walk -> load an item of its type and
memorise the PI vector omega (the site) -> home to that type's sink -> offload -> locate: follow
omega back to the site; an item of its type seen there -> load, otherwise -> explore. The item
type never changes and no robot talks to another.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from typing import Annotated, Any

import numpy as np
from numba import njit

from epuck_swarm import state
from epuck_swarm.contract import ITEM_KINDS, STOP, Action, Controller, Kind, Perception, steer
from epuck_swarm.navigation import to_compass
from epuck_swarm.registry import ControllerSpec
from epuck_swarm.seeding import UniformDraws
from epuck_swarm.state import Field, columns
from epuck_swarm.statemachine import StateMachine
from epuck_swarm.swarm import Commands, Senses, SwarmProgram, senses_tuple
from epuck_swarm.validation import above, at_least, check, one_of

from . import kernels, moves, saved
from .walking import WalkParams

# Enum members as module constants: ``Kind.X`` is a slow class-attribute lookup in the
# per-robot, per-step path (about 0.17 us each on Python 3.11).
_NOTHING = Kind.NOTHING
_P = Kind.P
_NP = Kind.NP

SECTION = "desert_ant"


#: How a loaded desert ant finds its way home.
HOME_BY = ("pi", "beacon")


@dataclass(frozen=True)
class DesertAntParams(WalkParams):
    """Parameters of the desert ant (all unpublished in the source; algorithms.md §10).

    The random walk's fields (M and the wall rule) come from :class:`WalkParams`. The
    avoidance field of view f is an engine parameter (``navigation.field_of_view``), shared
    by every algorithm, so it is not repeated here.

    Attributes:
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
        home_by: ``pi`` (default): the robot homes along its PI vector, as the source's
            desert ant does (algorithms.md §4.2, step 3): it heads by path integration for the
            sink of the carried kind, where its PI frame puts it (read from the beacons on its
            first step, beside the sinks, and moved to where it last delivered that kind),
            and the sink's beacon guides it over the last ``pi_handover`` cells.
            ``beacon``: by the beacon all the way, as the naive forager does. Homing by PI
            to the start cell before the first delivery would jam the nest at Lambda = 500,
            c = 1, which is why the PI frame moves to the last delivery. The continuous
            backend's default is ``beacon`` (:data:`CONTINUOUS_DEFAULTS`): on the grid PI
            homing delivers more (scenario B, 8 runs: final E_P 0.918 against 0.891), on the
            body less (the cross-validation design, 32 runs paired by seed: E_P 0.368 by PI
            against 0.408 by beacon, higher in 29; docs/cross-validation.md).
        pi_handover: within this distance of the remembered sink position (cells) the beacon
            takes over. 2: another robot may stand where this one delivered last time, and
            the delivery zone reaches round the sink; the beacon's at_sink says when it is
            there.
    """

    arrival_radius: Annotated[float, above(0)] = 1.5
    t_load: Annotated[int, at_least(1, unit="steps")] = 15
    t_forage: Annotated[int, at_least(1, unit="steps")] = 1000
    home_by: Annotated[str, one_of(*HOME_BY)] = "pi"
    pi_handover: Annotated[float, above(0)] = 2.0

    def __post_init__(self):
        check(self, SECTION)


class State(Enum):
    """The desert ant's states (algorithms.md §4.2 steps 1-5)."""

    EXPLORE = "explore"
    LOAD = "load"
    HOME = "home"
    OFFLOAD = "offload"
    LOCATE = "locate"


class DesertAnt(StateMachine):
    """One desert-ant robot. Its item type never changes.

    Each state runs once per step: a step that changes state does not also run the new state
    (algorithms.md §4), except that exploring keeps walking on the step it sees an item.

    Attributes:
        item_type: varsigma, the item type it forages.
        site: omega, its PI position when it last gripped an item (None before the first).
        nest: where each kind's sink lies in its PI frame: from the beacons on its first
            step, then its position when it last delivered that kind. PI homing heads there.
    """

    role = "forager"
    #: One robot's state in a checkpoint (``controllers.saved``): the site and the nest
    #: as arrays with flags, since either may be unknown yet.
    CHECKPOINT_STATE: tuple[Field, ...] = (
        *saved.forager(State),
        Field("delivering", "int64", enum=Kind, attr="_delivering"),
        *saved.SITE,
        Field("nest", "float64", (2, 2)),
        Field("has_nest", "bool", (2,)),
    )
    _CUSTOM: tuple[str, ...] = ("site", "has_site", "nest", "has_nest")

    def __init__(self, params: DesertAntParams, rng: np.random.Generator, item_type: Kind):
        self.params = params
        self.item_type = item_type
        self.draw = UniformDraws(rng)  # every draw of this robot, in one stream
        self.walk = params.random_walk(self.draw)
        self.site: tuple[float, float] | None = None
        self.nest: dict[Kind, tuple[float, float]] = {}
        self._delivering = item_type  # the kind being offloaded
        self._state = State.EXPLORE
        self._steps = 0  # i_state: steps in the current state, this one included
        self._blind = 0  # first explore steps that ignore items (after a failed grip)

    def checkpoint_state(self) -> dict[str, Any]:
        """The declared fields (``CHECKPOINT_STATE``)."""
        nest = [self.nest.get(k) for k in ITEM_KINDS]
        return {
            **state.read(self, state.plain(self.CHECKPOINT_STATE, *self._CUSTOM)),
            **saved.site_values(self.site),
            "nest": [(0.0, 0.0) if n is None else n for n in nest],
            "has_nest": [n is not None for n in nest],
        }

    def restore_state(self, values: dict[str, Any]) -> None:
        """Lay a checkpoint's fields over this fresh robot."""
        state.write(self, state.plain(self.CHECKPOINT_STATE, *self._CUSTOM), values)
        self.site = saved.site_of(values)
        self.nest = {
            k: (float(xy[0]), float(xy[1]))
            for k, xy, known in zip(ITEM_KINDS, values["nest"], values["has_nest"], strict=True)
            if known
        }

    def act(self, p: Perception) -> Action:
        """One step of the state machine."""
        if not self.nest:  # the first step, beside the sinks: where they lie in the PI frame
            for kind in (_P, _NP):
                beacon = p.beacon(kind)
                dx, dy = to_compass(beacon.bearing, beacon.distance, p.heading)
                self.nest[kind] = (p.position[0] + dx, p.position[1] + dy)
        self._steps += 1
        return self._handler(self, p)

    def _switch(self, state: State, blind: int = 0) -> Action:
        """Change state from the next step (algorithms.md §4: one state per step); stand still now.

        ``blind``: explore's first steps that ignore items, so that a robot walks away from
        an item it could not reach instead of driving at it again at once.
        """
        self._state = state
        self._steps = 0
        self._blind = blind
        if state is State.EXPLORE:
            self.walk.restart()
        return STOP

    def _explore(self, p: Perception) -> Action:
        walk = steer(self.walk.bearing(p))
        if self._steps > self._blind and p.nearest(self.item_type) is not None:
            self._switch(State.LOAD)
        return walk

    def _load(self, p: Perception) -> Action:
        if p.carrying != _NOTHING:  # last step's grip took
            return self._switch(State.HOME)
        if self.item_type in p.loadable:
            self.site = p.position  # omega: the current PI vector
            return moves.grip(self.item_type)
        drive = moves.approach(p, self.item_type)
        if drive is None:  # the item is gone (another robot took it)
            return self._switch(State.EXPLORE)
        if self._steps > self.params.t_load:  # out of reach: the grip failed
            return self._switch(State.EXPLORE, blind=self.params.t_load)
        return drive

    def _home(self, p: Perception) -> Action:
        if p.carrying == _NOTHING:  # nothing to bring (lost on the way): back to the site
            return self._switch(State.LOCATE)
        beacon = p.beacon(p.carrying)
        if beacon.at_sink:
            return self._switch(State.OFFLOAD)
        if self.params.home_by == "pi":
            nest = self.nest[p.carrying]
            if moves.distance_to(nest, p) > self.params.pi_handover:
                return moves.towards(nest, p)
        return moves.home(p, p.carrying)

    def _offload(self, p: Perception) -> Action:
        if p.carrying == _NOTHING:  # delivered: remember where, for PI homing next time
            self.nest[self._delivering] = p.position
            return self._switch(State.LOCATE)
        if self._steps > 1:  # the release was refused: not at the right sink after all
            return self._switch(State.HOME)
        self._delivering = p.carrying
        return moves.offload()

    def _locate(self, p: Perception) -> Action:
        if self.site is None:  # no site known yet
            return self._switch(State.EXPLORE)
        arrived = moves.distance_to(self.site, p) <= self.params.arrival_radius
        if arrived or self._steps > self.params.t_forage:
            if p.nearest(self.item_type) is not None:
                return self._switch(State.LOAD)
            return self._switch(State.EXPLORE)
        return moves.towards(self.site, p)


_STATES = {
    State.EXPLORE: DesertAnt._explore,
    State.LOAD: DesertAnt._load,
    State.HOME: DesertAnt._home,
    State.OFFLOAD: DesertAnt._offload,
    State.LOCATE: DesertAnt._locate,
}
DesertAnt.bind_handlers(_STATES)


#: Defaults of the continuous backend that differ from the dataclass's (grid-calibrated)
#: ones; each has its evidence in the :class:`DesertAntParams` docstring.
CONTINUOUS_DEFAULTS = {"home_by": "beacon"}


def build_swarm(
    params: DesertAntParams, item_types: list[Kind], rngs: list[np.random.Generator]
) -> list[Controller]:
    """A desert-ant swarm: every robot explores from next to the sinks."""
    return [DesertAnt(params, rng, kind) for kind, rng in zip(item_types, rngs, strict=True)]


# --------------------------------------------------------------------------- swarm path
EXPLORE, LOAD, HOME, OFFLOAD, LOCATE = 0, 1, 2, 3, 4  # the codes of DesertAntProgram.STATES


@njit(cache=True, nogil=True)
def ant_step(i, ant, prm, sn, cm, buf, pos):  # pragma: no cover
    """:meth:`DesertAnt.act` for robot i (``kernels`` has each move's Python twin).

    ``ant``: the state columns (state, item_type, steps, blind, walk direction, walk left,
    site (n, 2), has_site, nest (n, 2, 2), has_nest, delivering); ``prm``: the parameters
    (t_load, t_forage, arrival_radius, pi_homing, pi_handover, M, wall clarity, wall
    window); ``sn``: the senses; ``cm``: the command columns.
    """
    state, item_type, steps, blind, w_dir, w_left, site, has_site, nest, has_nest, deliv = ant
    t_load, t_forage, arrival, pi_homing, handover, walk_max, clarity, window = prm
    prox, prox_kind, bearings, cam_kind, cam_bearing, cam_distance, cam_count = sn[:7]
    loadable, beacons, carrying, position, heading = sn[7:]
    c_heading, c_avoid, c_grip, c_release, c_target = cm
    if not has_nest[i]:  # the first step, beside the sinks: where they lie in the PI frame
        for k in range(2):
            dx, dy = kernels.compass(beacons[i, k, 0], beacons[i, k, 1], heading[i])
            nest[i, k, 0] = position[i, 0] + dx
            nest[i, k, 1] = position[i, 1] + dy
        has_nest[i] = True
    steps[i] += 1
    st = state[i]
    kind = item_type[i]
    load = carrying[i]
    if st == EXPLORE:
        b = kernels.walk_bearing(
            i, w_dir, w_left, walk_max, clarity, window, heading, prox, prox_kind, bearings,
            buf, pos,
        )  # fmt: skip
        kernels.steer(c_heading, c_avoid, c_target, i, b)
        if steps[i] > blind[i] and kernels.nearest(cam_kind, cam_count, i, kind) >= 0:
            state[i], steps[i], blind[i] = LOAD, 0, 0
    elif st == LOAD:
        if load != 0:  # last step's grip took
            state[i], steps[i], blind[i] = HOME, 0, 0
        elif loadable[i, kind - 1]:
            site[i, 0], site[i, 1] = position[i, 0], position[i, 1]  # omega
            has_site[i] = True
            c_grip[i] = kind
        else:
            q = kernels.nearest(cam_kind, cam_count, i, kind)
            if q < 0:  # the item is gone
                state[i], steps[i], blind[i] = EXPLORE, 0, 0
                w_left[i] = 0.0
            elif steps[i] > t_load:  # out of reach: the grip failed
                state[i], steps[i], blind[i] = EXPLORE, 0, t_load
                w_left[i] = 0.0
            else:
                kernels.drive_at(
                    c_heading, c_avoid, c_target, i, cam_bearing[i, q], cam_distance[i, q]
                )
    elif st == HOME:
        if load == 0:  # nothing to bring: back to the site
            state[i], steps[i], blind[i] = LOCATE, 0, 0
        elif beacons[i, load - 1, 2] > 0.5:
            state[i], steps[i], blind[i] = OFFLOAD, 0, 0
        else:
            nx, ny = nest[i, load - 1, 0], nest[i, load - 1, 1]
            if pi_homing and kernels.distance_to(nx, ny, position, i) > handover:
                b = kernels.bearing_to(nx, ny, position, heading, i)
            else:
                b = beacons[i, load - 1, 0]
            kernels.steer(c_heading, c_avoid, c_target, i, b)
    elif st == OFFLOAD:
        if load == 0:  # delivered: remember where, for PI homing next time
            d = deliv[i] - 1
            nest[i, d, 0], nest[i, d, 1] = position[i, 0], position[i, 1]
            state[i], steps[i], blind[i] = LOCATE, 0, 0
        elif steps[i] > 1:  # the release was refused
            state[i], steps[i], blind[i] = HOME, 0, 0
        else:
            deliv[i] = load
            c_release[i] = True
    else:  # LOCATE
        if not has_site[i]:
            state[i], steps[i], blind[i] = EXPLORE, 0, 0
            w_left[i] = 0.0
        else:
            sx, sy = site[i, 0], site[i, 1]
            arrived = kernels.distance_to(sx, sy, position, i) <= arrival
            if arrived or steps[i] > t_forage:
                if kernels.nearest(cam_kind, cam_count, i, kind) >= 0:
                    state[i], steps[i], blind[i] = LOAD, 0, 0
                else:
                    state[i], steps[i], blind[i] = EXPLORE, 0, 0
                    w_left[i] = 0.0
            else:
                b = kernels.bearing_to(sx, sy, position, heading, i)
                kernels.steer(c_heading, c_avoid, c_target, i, b)


@njit(cache=True, nogil=True)
def _decide(alive, ant, prm, sn, cm, buf, pos):  # pragma: no cover
    for i in range(alive.shape[0]):
        if alive[i]:
            ant_step(i, ant, prm, sn, cm, buf, pos)


class DesertAntProgram(SwarmProgram):
    """The desert-ant swarm on the swarm path: :class:`DesertAnt`'s state as columns."""

    STATES = tuple(s.value for s in State)
    ROLES = (DesertAnt.role,)
    DRAWS_PER_STEP = 2  # a walk leg
    CHECKPOINT_STATE = (
        *SwarmProgram.CHECKPOINT_STATE,
        *columns("int64", "steps", "blind", "delivering"),
        *columns("float64", "walk_direction", "walk_remaining"),
        *columns("float64", "site", shape=(2,)),
        *columns("float64", "nest", shape=(2, 2)),
        *columns("bool", "has_site", "has_nest"),
    )

    def __init__(self, params: Any, item_types: list[Kind], rngs: list[np.random.Generator]):
        super().__init__(item_types, rngs)
        self.params = params
        n = self.n
        self.steps = np.zeros(n, dtype=np.int64)
        self.blind = np.zeros(n, dtype=np.int64)
        self.walk_direction = np.zeros(n)
        self.walk_remaining = np.zeros(n)
        self.site = np.zeros((n, 2))
        self.has_site = np.zeros(n, dtype=np.bool_)
        self.nest = np.zeros((n, 2, 2))
        self.has_nest = np.zeros(n, dtype=np.bool_)
        self.delivering = self.item_type.copy()

    def ant_columns(self) -> tuple:
        """The columns :func:`ant_step` reads and writes."""
        return (
            self.state, self.item_type, self.steps, self.blind, self.walk_direction,
            self.walk_remaining, self.site, self.has_site, self.nest, self.has_nest,
            self.delivering,
        )  # fmt: skip

    def ant_params(self) -> tuple:
        """The parameters :func:`ant_step` reads."""
        p = self.params
        return (
            int(p.t_load), int(p.t_forage), float(p.arrival_radius), p.home_by == "pi",
            float(p.pi_handover), float(p.walk_max_length), float(p.walk_wall_clarity),
            float(p.walk_wall_window),
        )  # fmt: skip

    def decide(self, s: Senses) -> Commands:
        """Every robot's step (:func:`ant_step`)."""
        c = Commands(self.n)
        _decide(
            s.alive, self.ant_columns(), self.ant_params(), senses_tuple(s), c.columns(),
            self.draws.buffer, self.draws.pos,
        )  # fmt: skip
        return c


SPEC = ControllerSpec(
    SECTION,
    DesertAntParams,
    build_swarm,
    states=tuple(s.value for s in State),
    roles=(DesertAnt.role,),
    backend_defaults={"continuous": CONTINUOUS_DEFAULTS},
    program=DesertAntProgram,
)
