"""The honey-bee forager (algorithms.md §4.3): site memory, dance recruitment, division of labour.

Three roles. A *scout* explores, loads an item of its type, measures the site's quality mu and
memorises its PI vector omega, homes and offloads; a good P site (mu > Phi) is advertised by a
dance at the sink, any other site the scout forages itself as an *employed forager*. An
*unemployed forager* waits at the sink until a dance recruits it (probability alpha per dance
heard per step) or, after t_wait steps, becomes a scout. An employed forager walks to its site,
loads or searches locally, homes and returns, until the site runs dry; then it waits again.

Item-type division of labour (algorithms.md §4.3 rules 1-3): a P scout turns NP after f_max
fruitless steps; an NP employed forager turns P when it fails to relocate its site or sees a P item;
only P sites are danced. The robots communicate only through :class:`Dance` broadcasts (its
``message_type``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum
from typing import Annotated, Any, NamedTuple

import numpy as np
from numba import njit

from epuck_swarm import state
from epuck_swarm.compiled import wrap
from epuck_swarm.contract import (
    STOP,
    Action,
    Controller,
    Detection,
    Kind,
    Message,
    Perception,
    steer,
)
from epuck_swarm.navigation import RandomWalk, to_compass
from epuck_swarm.registry import ControllerSpec, FaultHooks, Recruitment
from epuck_swarm.seeding import UniformDraws
from epuck_swarm.state import N_ROBOTS, RAGGED, Field, columns
from epuck_swarm.statemachine import StateMachine
from epuck_swarm.swarm import Commands, Senses, SwarmProgram, senses_tuple
from epuck_swarm.validation import above, at_least, between, check, one_of

from . import kernels, moves, saved
from .walking import WalkParams

# Enum members as module constants: ``Kind.X`` is a slow class-attribute lookup in the
# per-robot, per-step path (about 0.17 us each on Python 3.11).
_NOTHING = Kind.NOTHING
_NP = Kind.NP
_P = Kind.P

SECTION = "honey_bee"


class Dance(NamedTuple):
    """What a dancing scout advertises: a site, its quality and the item type found there.

    The honey bee's broadcast payload (``ControllerSpec.message_type``); a listener hears it
    as ``Message.payload``.

    Attributes:
        site_offset: vector from the dancer to the site in the shared compass frame (cells).
        quality: the site quality mu in [0, 1].
        kind: the item type of the site.
    """

    site_offset: tuple[float, float]
    quality: float
    kind: Kind


#: What an unloaded scout back at the sink after t_explore becomes (algorithms.md §10).
EMPTY_SCOUT_ROLES = ("unemployed", "scout")


#: How a scout rates the site of the item it grips (``quality_model``).
QUALITY_MODELS = ("front", "linear")


@dataclass(frozen=True)
class HoneyBeeParams(WalkParams):
    """Parameters of the honey bee (and its random walk, :class:`WalkParams`).

    Published (algorithms.md §4.3): t_wait, f_max, phi, rho. The rest are unpublished
    (algorithms.md §10): each default says why it was chosen. The avoidance field of view f
    is the engine parameter ``navigation.field_of_view``, shared by every algorithm.

    Attributes:
        t_wait: steps an unemployed forager waits for a dance before it scouts. 200 (source).
        f_max: steps a P scout explores without finding a P item before it turns NP (rule 1),
            counted from the start of its exploration, failed grips included (a failed grip
            found nothing). 100 (source).
        phi: Phi, the site quality a P site must exceed to be danced. 0.8 (source).
        rho: probability that a scout becomes an employed forager of its site after dancing
            (the pseudo-code reading, algorithms.md §10). 0.1 (source).
        t_explore: the longest a scout explores before it homes empty (steps), counted like
            f_max. 300 = f_max + t_wait: a scout that turned NP at f_max still searches for
            NP as long as an unemployed forager waits for a dance.
        t_dance: steps a dance lasts (broadcasting every step). 20: the time a forager needs
            to walk 20 cells, so robots that reach the sink during a dance still hear it.
        alpha: probability that a waiting robot accepts one dance heard in one step. 0.05:
            over a full dance a listener is recruited with probability 1 - 0.95^20 = 0.64, so a
            dance recruits most but not all of its audience and some robots stay in reserve.
        t_ls: the longest local search at a site (steps). 40: enough for about eight 5-cell
            search legs, a patch twice the camera range across; longer searches mostly
            re-cover seen ground.
        t_forage: the most steps in locate before the forager gives up walking to its site
            and starts loading where it is (a blocked path). 1000: longer than the straight
            walk to the farthest cell of the largest arena (500 x sqrt 2 = 707 cells).
        t_load: the most steps spent driving to a seen item before the grip counts as failed
            (a scout then explores, ignoring items for as many steps again). 15: three times
            the 5 steps needed to cross the camera range.
        scout_share: X, the fraction of robots that start as scouts (the rest wait). 0.9:
            scenario B's tau falls from 0.8 to near 0 within 200 steps, and waiting robots keep
            their initial item type until t_wait = 200, so at most about a tenth can be waiting.
        search_max_length: the longest random leg of a local search (steps). 5: one camera
            range, so each leg brings a new patch of the site into view without leaving it.
        arrival_radius: the PI vector counts as exhausted within this distance of omega
            (cells). 1.5: wider than the e-puck's turning circle at cruise speed (about 1.3
            cells), inside the 5-cell camera range.
        quality_model: how a scout measures mu_P, "the estimated density of items of type
            varsigma in the local vicinity of the found item" (algorithms.md §4.3, 10), when it
            grips the item. ``front`` (default): mu = (1/n) sum_j k'_j over the n distance sensors
            within ``quality_fov`` / 2 of straight ahead, where k'_j is 1 if sensor j sees an
            item of the type with a reading of at least ``quality_reading`` and 0 otherwise:
            the sensors that look past the gripped item into the site, with a step response.
            ``linear``: over all 8 sensors with the linear k_j as sensed (with it no scout of
            scenario B exceeds Phi: the rear sensors look back down the tunnel the scout
            came along). docs/calibration.md has the evidence.
        quality_reading: the step of ``front``: the reading k_j at which a sensor counts an
            item. 0.8: an item within one cell of the body with the source's 5-cell linear
            sensor (algorithms.md §2), i.e. the gripped item's neighbours and the next ring, the
            site rather than the arena.
        quality_fov: the width of the fan of sensors ``front`` averages over (rad). pi/2:
            the sensors at 0 and +-45 degrees, which face the gripped item and its two
            neighbours on either side.
        make_way_touch: a waiting or dancing robot steps away from a robot whose distance
            reading k_j is at least this, so that robots delivering through the crowd at the
            sink are not walled in. 0.9: within half a cell of its body (k falls linearly
            over the 5-cell sensor range), i.e. pressing on it; waiting robots then settle
            about half a cell apart instead of jostling.
        make_way: whether waiting and dancing robots move aside (out of a delivery zone,
            away from a robot pressing on them) rather than stand still at the sink, as the
            source has them (algorithms.md §10; default True; docs/calibration.md).
        empty_scout_role: what an unloaded scout reaching the sink after t_explore becomes
            (algorithms.md §10): ``unemployed`` (default: waits for a dance, as a bee that
            found nothing would) or ``scout`` (explores again at once).
        empty_scout_p: that scout's item type becomes P (algorithms.md §10; default True: the
            same reset a waiting robot gets when it turns scout, so P is tried again first).
        refresh_site: an employed forager's omega moves to the pick-up point of its last item
            (algorithms.md §10; default True: site fidelity follows the items as a site is
            eaten away); False keeps the site it was recruited to or found as a scout.
        rule2_site: an NP forager that turns P on seeing a P item (rule 2) takes that item's
            position as its site (algorithms.md §10; default True: its NP site says nothing
            about P, and it goes for the item it saw); False keeps omega.
    """

    t_wait: Annotated[int, at_least(1, unit="steps")] = 200
    f_max: Annotated[int, at_least(1, unit="steps")] = 100
    phi: Annotated[float, between(0, 1)] = 0.8
    rho: Annotated[float, between(0, 1)] = 0.1
    t_explore: Annotated[int, at_least(1, unit="steps")] = 300
    t_dance: Annotated[int, at_least(1, unit="steps")] = 20
    alpha: Annotated[float, between(0, 1)] = 0.05
    t_ls: Annotated[int, at_least(1, unit="steps")] = 40
    t_forage: Annotated[int, at_least(1, unit="steps")] = 1000
    t_load: Annotated[int, at_least(1, unit="steps")] = 15
    scout_share: Annotated[float, between(0, 1)] = 0.9
    search_max_length: Annotated[float, above(0)] = 5.0
    arrival_radius: Annotated[float, above(0)] = 1.5
    quality_model: Annotated[str, one_of(*QUALITY_MODELS)] = "front"
    quality_reading: Annotated[float, between(0, 1)] = 0.8
    quality_fov: Annotated[float, above(0, high=2 * math.pi, unit="radians")] = math.pi / 2
    make_way_touch: Annotated[float, between(0, 1)] = 0.9
    make_way: bool = True
    empty_scout_role: Annotated[str, one_of(*EMPTY_SCOUT_ROLES)] = "unemployed"
    empty_scout_p: bool = True
    refresh_site: bool = True
    rule2_site: bool = True

    def __post_init__(self):
        check(self, SECTION)


class Role(Enum):
    """The three roles of the honey bee."""

    SCOUT = "scout"
    UNEMPLOYED = "unemployed"
    EMPLOYED = "employed"


_EMPLOYED = Role.EMPLOYED  # read by every robot every step (see _NOTHING above)


class State(Enum):
    """The honey bee's states; ``load``, ``homing`` and ``offload`` serve two roles."""

    EXPLORE = "explore"  # scout
    LOAD = "load"  # scout (the grip of explore) and employed
    HOMING = "homing"  # scout and employed
    OFFLOAD = "offload"  # scout and employed: the last step of homing
    DANCE = "dance"  # scout
    WAIT = "wait"  # unemployed
    LOCATE = "locate"  # employed
    LOCAL_SEARCH = "local_search"  # employed


class HoneyBee(StateMachine):
    """One honey-bee robot.

    Each state runs once per step: a step that changes state does not also run the new state
    (algorithms.md §4), except that exploring keeps walking on the step it sees an item.

    Attributes:
        item_type: varsigma, the item type it forages now.
        site: omega, the site in its own PI frame (None while it knows none).
        quality: mu of the site (measured as a scout, or heard in a dance).
        faulty_quality: None for a sound robot; a fault injector sets it (to 1.0) on a
            faulty scout, whose every quality measurement then reads this value, so it
            dances every P site it finds and its dances advertise this mu.
        dances: dances this robot started.
        recruited: dances this robot accepted.
        qualities: the P site qualities it measured as a P scout, one per P item it gripped.
    """

    #: One robot's state in a checkpoint (``controllers.saved``), named as the program's
    #: columns: the site and the faulty quality as values with flags, since either may be
    #: None.
    CHECKPOINT_STATE = (
        *saved.forager(State),
        Field("role", "int64", enum=Role, attr="_role"),
        Field("trip", "int64", attr="_trip"),
        *RandomWalk.saved("search"),
        *saved.SITE,
        Field("quality", "float64"),
        Field("faulty", "bool"),
        Field("faulty_quality", "float64"),
        Field("dances", "int64"),
        Field("recruited", "int64"),
        Field("qualities", "float64", (RAGGED,)),
    )
    _CUSTOM = ("site", "has_site", "faulty", "faulty_quality")

    def __init__(
        self, params: HoneyBeeParams, rng: np.random.Generator, item_type: Kind, role: Role
    ):
        self.params = params
        self.draw = UniformDraws(rng)  # every draw of this robot, in one stream
        self.item_type = item_type
        self.walk = params.random_walk(self.draw)
        self.search = params.random_walk(self.draw, params.search_max_length)
        self.site: tuple[float, float] | None = None
        self.quality = 0.0
        self.faulty_quality: float | None = None
        self.dances = 0
        self.recruited = 0
        self.qualities: list[float] = []
        self._set_role(role)
        self._state = State.EXPLORE if role is Role.SCOUT else State.WAIT
        self._steps = 0  # i_state: steps in the current state, this one included
        self._trip = 0  # steps since the scout set out to explore (f_max and t_explore)
        self._blind = 0  # first explore steps that ignore items (after a failed grip)

    def checkpoint_state(self) -> dict[str, Any]:
        """The declared fields (``CHECKPOINT_STATE``)."""
        faulty = self.faulty_quality
        return {
            **state.read(self, state.plain(self.CHECKPOINT_STATE, *self._CUSTOM)),
            **saved.site_values(self.site),
            "faulty": faulty is not None,
            "faulty_quality": 0.0 if faulty is None else faulty,
        }

    def restore_state(self, values: dict[str, Any]) -> None:
        """Lay a checkpoint's fields over this fresh robot (its role through ``_set_role``)."""
        state.write(self, state.plain(self.CHECKPOINT_STATE, *self._CUSTOM), values)
        self._set_role(self._role)
        self.site = saved.site_of(values)
        self.faulty_quality = values["faulty_quality"] if values["faulty"] else None

    def _set_role(self, role: Role) -> None:
        self._role = role
        #: The current role's name, a plain attribute: observers read it every step.
        self.role = role.value

    def act(self, p: Perception) -> Action:
        """One step of the state machine."""
        self._steps += 1
        if self._role is _EMPLOYED and self.item_type == _NP:
            seen = p.nearest(_P)
            if seen is not None:  # rule 2: an NP forager that sees a P item turns P
                self.item_type = _P
                if self.params.rule2_site:
                    self.site = _sighted(seen, p)
        return self._handler(self, p)

    def _switch(self, state: State, role: Role | None = None, blind: int = 0) -> Action:
        """Change state (and role) from the next step (algorithms.md §4: one state per step).

        ``blind``: explore's first steps that ignore items, so that a scout walks away from
        an item it could not reach instead of driving at it again at once. A scout that sets
        out to explore (from any state but a failed grip) starts its trip clock.
        """
        if state is State.EXPLORE:
            self.walk.restart()
            if self._state is not State.LOAD or (role or self._role) is not Role.SCOUT:
                self._trip = 0
        elif state is State.LOCAL_SEARCH:
            self.search.restart()
        self._state = state
        if role is not None:
            self._set_role(role)
        self._steps = 0
        self._blind = blind
        return STOP

    # -- scout -------------------------------------------------------------------------

    def _explore(self, p: Perception) -> Action:
        prm = self.params
        self._trip += 1
        walk = steer(self.walk.bearing(p))
        if self._steps > self._blind and p.nearest(self.item_type) is not None:
            self._switch(State.LOAD)
            return walk
        if self._trip > prm.t_explore:
            return self._switch(State.HOMING)
        if self._trip > prm.f_max:
            self.item_type = _NP  # rule 1 (a no-op for an NP scout)
        return walk

    def _dance(self, p: Perception) -> Action:
        if self._steps > self.params.t_dance:
            if self.draw() < self.params.rho:
                return self._switch(State.LOCATE, Role.EMPLOYED)
            return self._switch(State.EXPLORE)
        if self._steps == 1:
            self.dances += 1
        assert self.site is not None  # a scout dances after gripping, which set its site
        x, y = p.position
        dance = Dance(
            site_offset=(self.site[0] - x, self.site[1] - y),
            quality=self.quality,
            kind=self.item_type,
        )
        return self._stand(p)._replace(broadcast=dance)

    def _stand(self, p: Perception) -> Action:
        """Where a waiting or dancing robot stands: aside (``make_way``) or still."""
        if self.params.make_way:
            return moves.make_way(p, self.params.make_way_touch)
        return STOP

    # -- scout and employed forager ----------------------------------------------------

    def _load(self, p: Perception) -> Action:
        if self._role is Role.SCOUT:
            self._trip += 1
        if p.carrying != _NOTHING:  # last step's grip took
            if self._role is Role.SCOUT and p.carrying == _P:
                self.qualities.append(self.quality)  # one per P item found, not per attempt
            return self._switch(State.HOMING)
        if self.item_type in p.loadable:
            return self._grip(p)
        drive = moves.approach(p, self.item_type)
        timeout = self._steps > self.params.t_load
        if drive is not None and not timeout:
            return drive
        if self._role is Role.SCOUT:  # the grip failed: keep exploring
            return self._switch(State.EXPLORE, blind=self.params.t_load if timeout else 0)
        return self._switch(State.LOCAL_SEARCH)  # nothing (reachable) in the vicinity

    def _grip(self, p: Perception) -> Action:
        """Grip, remembering the site: a scout measures it, a forager may move omega here."""
        if self._role is Role.SCOUT:
            prm = self.params
            self.quality = (
                moves.site_quality(
                    p, self.item_type, prm.quality_model, prm.quality_reading, prm.quality_fov
                )
                if self.faulty_quality is None
                else self.faulty_quality
            )
            self.site = p.position
        elif self.params.refresh_site:
            self.site = p.position
        return moves.grip(self.item_type)

    def _homing(self, p: Perception) -> Action:
        if p.carrying != _NOTHING:
            if p.beacon(p.carrying).at_sink:
                return self._switch(State.OFFLOAD)
            return moves.home(p, p.carrying)
        if p.beacon(self.item_type).at_sink:
            return self._arrive_empty()
        return moves.home(p, self.item_type)

    def _offload(self, p: Perception) -> Action:
        if p.carrying == _NOTHING:  # delivered
            return self._after_offload()
        if self._steps > 1:  # the release was refused: not at the right sink after all
            return self._switch(State.HOMING)
        return moves.offload()

    def _after_offload(self) -> Action:
        if self._role is Role.SCOUT:
            if self.item_type == _P and self.quality > self.params.phi:  # rule 3: P only
                return self._switch(State.DANCE)
            return self._switch(State.LOCATE, Role.EMPLOYED)
        return self._switch(State.LOCATE)

    def _arrive_empty(self) -> Action:
        if self._role is Role.SCOUT:  # explored t_explore steps in vain (algorithms.md §10)
            if self.params.empty_scout_p:
                self.item_type = _P
            if self.params.empty_scout_role == Role.SCOUT.value:
                return self._switch(State.EXPLORE)
        # an employed forager back empty: its site is likely depleted
        return self._switch(State.WAIT, Role.UNEMPLOYED)

    # -- unemployed forager ------------------------------------------------------------

    def _wait(self, p: Perception) -> Action:
        if self._steps >= self.params.t_wait:
            self.item_type = _P
            return self._switch(State.EXPLORE, Role.SCOUT)
        for message in p.messages:
            if self.draw() < self.params.alpha:
                self._accept(message, p)
                self.recruited += 1
                return self._switch(State.LOCATE, Role.EMPLOYED)
        return self._stand(p)

    def _accept(self, message: Message, p: Perception) -> None:
        """Take the dance's site, re-expressed in this robot's own PI frame, mu and type."""
        dx, dy = to_compass(message.bearing, message.distance, p.heading)
        dance = message.payload
        ox, oy = dance.site_offset
        self.site = (p.position[0] + dx + ox, p.position[1] + dy + oy)
        self.quality = dance.quality
        self.item_type = dance.kind

    # -- employed forager --------------------------------------------------------------

    def _locate(self, p: Perception) -> Action:
        if self.site is None:  # cannot happen through the algorithm; search where it stands
            return self._switch(State.LOCAL_SEARCH)
        arrived = moves.distance_to(self.site, p) <= self.params.arrival_radius
        seen = p.nearest(self.item_type) is not None
        if arrived or seen or self._steps > self.params.t_forage:
            return self._switch(State.LOAD)
        return moves.towards(self.site, p)

    def _local_search(self, p: Perception) -> Action:
        if p.carrying != _NOTHING:  # last step's grip took
            return self._switch(State.HOMING)
        if self._steps > self.params.t_ls:  # the site is not there any more
            self.item_type = _P  # rule 2: failing to relocate turns an NP forager P
            return self._switch(State.HOMING)
        if self.item_type in p.loadable:
            return self._grip(p)
        drive = moves.approach(p, self.item_type)
        return drive if drive is not None else steer(self.search.bearing(p))


def _sighted(seen: Detection, p: Perception) -> tuple[float, float]:
    """Where a camera detection lies in the robot's PI frame."""
    dx, dy = to_compass(seen.bearing, seen.distance, p.heading)
    return (p.position[0] + dx, p.position[1] + dy)


_STATES = {
    State.EXPLORE: HoneyBee._explore,
    State.LOAD: HoneyBee._load,
    State.HOMING: HoneyBee._homing,
    State.OFFLOAD: HoneyBee._offload,
    State.DANCE: HoneyBee._dance,
    State.WAIT: HoneyBee._wait,
    State.LOCATE: HoneyBee._locate,
    State.LOCAL_SEARCH: HoneyBee._local_search,
}
HoneyBee.bind_handlers(_STATES)


def initial_roles(n: int, scout_share: float) -> list[Role]:
    """floor(X n) scouts spread evenly over the robot indices, the rest unemployed.

    Spreading (rather than taking the first robots) keeps the roles independent of however
    a backend orders its start cells, and needs no random draw.
    """
    return [
        Role.SCOUT
        if math.floor((i + 1) * scout_share) > math.floor(i * scout_share)
        else Role.UNEMPLOYED
        for i in range(n)
    ]


def build_swarm(
    params: HoneyBeeParams, item_types: list[Kind], rngs: list[np.random.Generator]
) -> list[Controller]:
    """A honey-bee swarm: X scouts exploring, the rest waiting; nobody is employed yet."""
    roles = initial_roles(len(item_types), params.scout_share)
    return [
        HoneyBee(params, rng, kind, role)
        for kind, rng, role in zip(item_types, rngs, roles, strict=True)
    ]


def swarm_measures(swarm: Sequence[HoneyBee]) -> dict[str, float]:
    """A run's recruitment: dances started and accepted, and the P site qualities measured.

    ``quality_P_over_phi`` is the share of P scouts' measurements above Phi (each such
    scout dances once it has delivered the item).
    """
    qualities = [q for b in swarm for q in b.qualities]
    phi = swarm[0].params.phi if swarm else 0.0
    return {
        "dances": sum(b.dances for b in swarm),
        "recruits": sum(b.recruited for b in swarm),
        "quality_P_measurements": len(qualities),
        "quality_P_mean": float(np.mean(qualities)) if qualities else float("nan"),
        "quality_P_over_phi": (
            float(np.mean(np.array(qualities) > phi)) if qualities else float("nan")
        ),
    }


def make_faulty(bee: HoneyBee) -> None:
    """A faulty scout: every site it measures reads mu = 1, so it dances every P site."""
    bee.faulty_quality = 1.0


# --------------------------------------------------------------------------- swarm path
# The codes of HoneyBeeProgram.STATES and ROLES (the Enums' orders).
EXPLORE, LOAD, HOMING, OFFLOAD, DANCE, WAIT, LOCATE, LOCAL_SEARCH = range(8)
SCOUT, UNEMPLOYED, EMPLOYED = range(3)
_P_, _NP_ = 1, 2


@njit(cache=True, nogil=True)
def _switch(i, bee, new, role, blind_steps):  # pragma: no cover
    """:meth:`HoneyBee._switch` (``role`` -1: unchanged); the robot stands this step."""
    state, roles, steps, trip, blind = bee[0], bee[1], bee[3], bee[4], bee[5]
    w_left, s_left = bee[7], bee[9]
    if new == EXPLORE:
        w_left[i] = 0.0
        if state[i] != LOAD or (role if role >= 0 else roles[i]) != SCOUT:
            trip[i] = 0
    elif new == LOCAL_SEARCH:
        s_left[i] = 0.0
    state[i] = new
    if role >= 0:
        roles[i] = role
    steps[i] = 0
    blind[i] = blind_steps


@njit(cache=True, nogil=True)
def _stand(i, make_way, touch, sn, cm):  # pragma: no cover
    """:meth:`HoneyBee._stand`: aside (``moves.make_way``) or still (the row's STOP)."""
    if not make_way:
        return
    prox, prox_kind, bearings, beacons = sn[0], sn[1], sn[2], sn[8]
    c_heading, c_avoid, c_target = cm[0], cm[1], cm[4]
    for k in range(2):
        if beacons[i, k, 2] > 0.5:
            kernels.steer(c_heading, c_avoid, c_target, i, wrap(beacons[i, k, 0] + math.pi))
            return
    push_x = 0.0
    push_y = 0.0
    for j in range(prox.shape[1]):
        k = prox[i, j]
        if prox_kind[i, j] == kernels.ROBOT and k >= touch:
            push_x -= k * math.cos(bearings[j])
            push_y -= k * math.sin(bearings[j])
    if push_x != 0.0 or push_y != 0.0:
        kernels.steer(c_heading, c_avoid, c_target, i, math.atan2(push_y, push_x))


@njit(cache=True, nogil=True)
def _quality(i, kind, linear, reading, fov, sn):  # pragma: no cover
    """``moves.site_quality`` of robot i's senses."""
    prox, prox_kind, bearings = sn[0], sn[1], sn[2]
    if linear:
        total = 0.0
        for j in range(prox.shape[1]):
            if prox_kind[i, j] == kind:
                total += prox[i, j]
        return total / prox.shape[1]
    half = fov / 2.0 + 1e-9
    n = 0
    hits = 0
    for j in range(prox.shape[1]):
        if abs(wrap(bearings[j])) <= half:
            n += 1
            if prox_kind[i, j] == kind and prox[i, j] >= reading:
                hits += 1
    return hits / n if n else 0.0


@njit(cache=True, nogil=True)
def _grip(i, bee, prm, sn, cm):  # pragma: no cover
    """:meth:`HoneyBee._grip`: a scout rates the site, a forager may move omega here."""
    roles, item_type, site, has_site, quality = bee[1], bee[2], bee[10], bee[11], bee[12]
    faulty, faulty_q = bee[13], bee[14]
    position = sn[10]
    if roles[i] == SCOUT:
        if faulty[i]:
            quality[i] = faulty_q[i]
        else:
            quality[i] = _quality(i, item_type[i], prm[12], prm[13], prm[14], sn)
        site[i, 0], site[i, 1] = position[i, 0], position[i, 1]
        has_site[i] = True
    elif prm[15]:  # refresh_site
        site[i, 0], site[i, 1] = position[i, 0], position[i, 1]
        has_site[i] = True
    cm[2][i] = item_type[i]


@njit(cache=True, nogil=True)
def bee_step(i, bee, prm, sn, msg, cm, payload, q_new, buf, pos):  # pragma: no cover
    """:meth:`HoneyBee.act` for robot i (each piece's Python twin is named on it)."""
    state, roles, item_type, steps, trip, blind = bee[:6]
    w_dir, w_left, s_dir, s_left, site, has_site, quality = bee[6:13]
    dances, recruited = bee[15], bee[16]
    t_wait, f_max, phi, rho, t_explore, t_dance, alpha, t_ls, t_forage, t_load = prm[:10]
    search_max, arrival = prm[10], prm[11]
    make_way, touch, rule2, empty_p, empty_scout = prm[16], prm[17], prm[18], prm[19], prm[20]
    walk_max, clarity, window = prm[21], prm[22], prm[23]
    prox, prox_kind, bearings, cam_kind, cam_bearing, cam_distance, cam_count = sn[:7]
    loadable, beacons, carrying, position, heading = sn[7:]
    msg_start, msg_bearing, msg_distance, msg_payload = msg
    c_heading, c_avoid, c_grip, c_release, c_target, c_broadcast = cm
    steps[i] += 1
    if roles[i] == EMPLOYED and item_type[i] == _NP_:
        q = kernels.nearest(cam_kind, cam_count, i, _P_)
        if q >= 0:  # rule 2: an NP forager that sees a P item turns P
            item_type[i] = _P_
            if rule2:
                dx, dy = kernels.compass(cam_bearing[i, q], cam_distance[i, q], heading[i])
                site[i, 0] = position[i, 0] + dx
                site[i, 1] = position[i, 1] + dy
                has_site[i] = True
    st = state[i]
    kind = item_type[i]
    load = carrying[i]
    if st == EXPLORE:
        trip[i] += 1
        b = kernels.walk_bearing(
            i, w_dir, w_left, walk_max, clarity, window, heading, prox, prox_kind, bearings,
            buf, pos,
        )  # fmt: skip
        if steps[i] > blind[i] and kernels.nearest(cam_kind, cam_count, i, kind) >= 0:
            _switch(i, bee, LOAD, -1, 0)
            kernels.steer(c_heading, c_avoid, c_target, i, b)
        elif trip[i] > t_explore:
            _switch(i, bee, HOMING, -1, 0)
        else:
            if trip[i] > f_max:
                item_type[i] = _NP_  # rule 1
            kernels.steer(c_heading, c_avoid, c_target, i, b)
    elif st == DANCE:
        if steps[i] > t_dance:
            if kernels.draw(buf, pos, i) < rho:
                _switch(i, bee, LOCATE, EMPLOYED, 0)
            else:
                _switch(i, bee, EXPLORE, -1, 0)
        else:
            if steps[i] == 1:
                dances[i] += 1
            payload[i, 0] = site[i, 0] - position[i, 0]
            payload[i, 1] = site[i, 1] - position[i, 1]
            payload[i, 2] = quality[i]
            payload[i, 3] = kind
            c_broadcast[i] = True
            _stand(i, make_way, touch, sn, cm)
    elif st == LOAD:
        if roles[i] == SCOUT:
            trip[i] += 1
        if load != 0:  # last step's grip took
            if roles[i] == SCOUT and load == _P_:
                q_new[i] = quality[i]
            _switch(i, bee, HOMING, -1, 0)
        elif loadable[i, kind - 1]:
            _grip(i, bee, prm, sn, cm)
        else:
            q = kernels.nearest(cam_kind, cam_count, i, kind)
            timeout = steps[i] > t_load
            if q >= 0 and not timeout:
                kernels.drive_at(
                    c_heading, c_avoid, c_target, i, cam_bearing[i, q], cam_distance[i, q]
                )
            elif roles[i] == SCOUT:  # the grip failed: keep exploring
                _switch(i, bee, EXPLORE, -1, t_load if timeout else 0)
            else:
                _switch(i, bee, LOCAL_SEARCH, -1, 0)
    elif st == HOMING:
        if load != 0:
            if beacons[i, load - 1, 2] > 0.5:
                _switch(i, bee, OFFLOAD, -1, 0)
            else:
                kernels.steer(c_heading, c_avoid, c_target, i, beacons[i, load - 1, 0])
        elif beacons[i, kind - 1, 2] > 0.5:  # back empty (_arrive_empty)
            if roles[i] == SCOUT:
                if empty_p:
                    item_type[i] = _P_
                if empty_scout:
                    _switch(i, bee, EXPLORE, -1, 0)
                else:
                    _switch(i, bee, WAIT, UNEMPLOYED, 0)
            else:
                _switch(i, bee, WAIT, UNEMPLOYED, 0)
        else:
            kernels.steer(c_heading, c_avoid, c_target, i, beacons[i, kind - 1, 0])
    elif st == OFFLOAD:
        if load == 0:  # delivered (_after_offload)
            if roles[i] == SCOUT:
                if kind == _P_ and quality[i] > phi:  # rule 3: P only
                    _switch(i, bee, DANCE, -1, 0)
                else:
                    _switch(i, bee, LOCATE, EMPLOYED, 0)
            else:
                _switch(i, bee, LOCATE, -1, 0)
        elif steps[i] > 1:  # the release was refused
            _switch(i, bee, HOMING, -1, 0)
        else:
            c_release[i] = True
    elif st == WAIT:
        if steps[i] >= t_wait:
            item_type[i] = _P_
            _switch(i, bee, EXPLORE, SCOUT, 0)
            return
        for m in range(msg_start[i], msg_start[i + 1]):
            if kernels.draw(buf, pos, i) < alpha:  # _accept
                dx, dy = kernels.compass(msg_bearing[m], msg_distance[m], heading[i])
                site[i, 0] = position[i, 0] + dx + msg_payload[m, 0]
                site[i, 1] = position[i, 1] + dy + msg_payload[m, 1]
                has_site[i] = True
                quality[i] = msg_payload[m, 2]
                item_type[i] = int(msg_payload[m, 3])
                recruited[i] += 1
                _switch(i, bee, LOCATE, EMPLOYED, 0)
                return
        _stand(i, make_way, touch, sn, cm)
    elif st == LOCATE:
        if not has_site[i]:
            _switch(i, bee, LOCAL_SEARCH, -1, 0)
            return
        sx, sy = site[i, 0], site[i, 1]
        arrived = kernels.distance_to(sx, sy, position, i) <= arrival
        seen = kernels.nearest(cam_kind, cam_count, i, kind) >= 0
        if arrived or seen or steps[i] > t_forage:
            _switch(i, bee, LOAD, -1, 0)
        else:
            b = kernels.bearing_to(sx, sy, position, heading, i)
            kernels.steer(c_heading, c_avoid, c_target, i, b)
    else:  # LOCAL_SEARCH
        if load != 0:  # last step's grip took
            _switch(i, bee, HOMING, -1, 0)
        elif steps[i] > t_ls:  # the site is not there any more
            item_type[i] = _P_  # rule 2
            _switch(i, bee, HOMING, -1, 0)
        elif loadable[i, kind - 1]:
            _grip(i, bee, prm, sn, cm)
        else:
            q = kernels.nearest(cam_kind, cam_count, i, kind)
            if q >= 0:
                kernels.drive_at(
                    c_heading, c_avoid, c_target, i, cam_bearing[i, q], cam_distance[i, q]
                )
            else:
                b = kernels.walk_bearing(
                    i, s_dir, s_left, search_max, clarity, window, heading, prox, prox_kind,
                    bearings, buf, pos,
                )  # fmt: skip
                kernels.steer(c_heading, c_avoid, c_target, i, b)


@njit(cache=True, nogil=True)
def _decide(alive, bee, prm, sn, msg, cm, payload, q_new, buf, pos):  # pragma: no cover
    for i in range(alive.shape[0]):
        if alive[i]:
            bee_step(i, bee, prm, sn, msg, cm, payload, q_new, buf, pos)


class HoneyBeeProgram(SwarmProgram):
    """The honey-bee swarm on the swarm path: :class:`HoneyBee`'s state as columns.

    A dance's payload row is (site offset x, y, quality, kind): :class:`Dance`'s fields.
    """

    STATES = tuple(s.value for s in State)
    ROLES = tuple(r.value for r in Role)
    PAYLOAD_WIDTH = 4
    DRAWS_PER_STEP = 2  # a walk or search leg, or the dance's end (plus one per dance heard)
    CHECKPOINT_STATE = (
        *SwarmProgram.CHECKPOINT_STATE,
        *columns("int64", "steps", "trip", "blind", "dances", "recruited"),
        *columns("float64", "walk_direction", "walk_remaining"),
        *columns("float64", "search_direction", "search_remaining"),
        *columns("float64", "site", shape=(2,)),
        *columns("float64", "quality", "faulty_quality"),
        *columns("bool", "has_site", "faulty"),
        Field("qualities", "float64", (N_ROBOTS, RAGGED)),
    )

    def __init__(
        self, params: HoneyBeeParams, item_types: list[Kind], rngs: list[np.random.Generator]
    ):
        super().__init__(item_types, rngs)
        self.params = params
        n = self.n
        roles = initial_roles(n, params.scout_share)
        self.role = np.array([self.ROLES.index(r.value) for r in roles], dtype=np.int64)
        self.state = np.where(self.role == SCOUT, EXPLORE, WAIT).astype(np.int64)
        self.steps = np.zeros(n, dtype=np.int64)
        self.trip = np.zeros(n, dtype=np.int64)
        self.blind = np.zeros(n, dtype=np.int64)
        self.walk_direction = np.zeros(n)
        self.walk_remaining = np.zeros(n)
        self.search_direction = np.zeros(n)
        self.search_remaining = np.zeros(n)
        self.site = np.zeros((n, 2))
        self.has_site = np.zeros(n, dtype=np.bool_)
        self.quality = np.zeros(n)
        self.faulty = np.zeros(n, dtype=np.bool_)
        self.faulty_quality = np.zeros(n)
        self.dances = np.zeros(n, dtype=np.int64)
        self.recruited = np.zeros(n, dtype=np.int64)
        #: Each robot's P site qualities measured as a P scout, in order.
        self.qualities: list[list[float]] = [[] for _ in range(n)]

    def _params(self) -> tuple:
        p = self.params
        return (
            int(p.t_wait), int(p.f_max), float(p.phi), float(p.rho), int(p.t_explore),
            int(p.t_dance), float(p.alpha), int(p.t_ls), int(p.t_forage), int(p.t_load),
            float(p.search_max_length), float(p.arrival_radius), p.quality_model == "linear",
            float(p.quality_reading), float(p.quality_fov), bool(p.refresh_site),
            bool(p.make_way), float(p.make_way_touch), bool(p.rule2_site),
            bool(p.empty_scout_p), p.empty_scout_role == Role.SCOUT.value,
            float(p.walk_max_length), float(p.walk_wall_clarity), float(p.walk_wall_window),
        )  # fmt: skip

    def decide(self, s: Senses) -> Commands:
        """Every robot's step (:func:`bee_step`)."""
        c = Commands(self.n, self.PAYLOAD_WIDTH)
        q_new = np.full(self.n, np.nan)
        bee = (
            self.state, self.role, self.item_type, self.steps, self.trip, self.blind,
            self.walk_direction, self.walk_remaining, self.search_direction,
            self.search_remaining, self.site, self.has_site, self.quality, self.faulty,
            self.faulty_quality, self.dances, self.recruited,
        )  # fmt: skip
        payload = s.msg_payload
        if payload.shape[1] != self.PAYLOAD_WIDTH:
            payload = np.zeros((payload.shape[0], self.PAYLOAD_WIDTH))
        _decide(
            s.alive, bee, self._params(), senses_tuple(s),
            (s.msg_start, s.msg_bearing, s.msg_distance, payload),
            (*c.columns(), c.broadcast), c.payload, q_new, self.draws.buffer, self.draws.pos,
        )  # fmt: skip
        for i in np.flatnonzero(~np.isnan(q_new)).tolist():
            self.qualities[i].append(float(q_new[i]))
        return c

    def make_faulty(self, i: int) -> None:
        """:func:`make_faulty` for robot i."""
        self.faulty[i] = True
        self.faulty_quality[i] = 1.0

    def measures(self) -> dict[str, float]:
        """:func:`swarm_measures` from the columns."""
        qualities = [q for row in self.qualities for q in row]
        phi = self.params.phi if self.n else 0.0
        return {
            "dances": int(self.dances.sum()),
            "recruits": int(self.recruited.sum()),
            "quality_P_measurements": len(qualities),
            "quality_P_mean": float(np.mean(qualities)) if qualities else float("nan"),
            "quality_P_over_phi": (
                float(np.mean(np.array(qualities) > phi)) if qualities else float("nan")
            ),
        }

    def payload(self, row: np.ndarray) -> Dance:
        """A payload row as the :class:`Dance` it stands for."""
        return Dance((float(row[0]), float(row[1])), float(row[2]), Kind(int(row[3])))

    def payload_row(self, payload: Any) -> list[float]:
        """A :class:`Dance` as a payload row."""
        return [*payload.site_offset, payload.quality, float(int(payload.kind))]


SPEC = ControllerSpec(
    SECTION,
    HoneyBeeParams,
    build_swarm,
    swarm_measures,
    states=tuple(s.value for s in State),
    roles=tuple(r.value for r in Role),
    # an unemployed forager waits at the sink: its item type is not being acted on
    waiting=(State.WAIT.value,),
    # the dancer recruits; so does a recruit walking to the danced site (algorithms.md §7)
    recruitment=Recruitment(
        recruiting=(State.DANCE.value,),
        walk=State.LOCATE.value,
        recruited_from=Role.UNEMPLOYED.value,
        recruited_to=Role.EMPLOYED.value,
    ),
    faults=FaultHooks(targets=tuple(r.value for r in Role), make_faulty=make_faulty),
    message_type=Dance,
    program=HoneyBeeProgram,
)
