"""The response-threshold forager: fixed thresholds choose between P and NP work.

Division of labour after Bonabeau, Theraulaz and Deneubourg (1996), as Krieger and Billeter
(2000) put it on foraging robots: every robot has a threshold for each item type, drawn once at
the start, and takes a type up with probability T = s^n / (s^n + theta^n) of that type's
stimulus s (:mod:`epuck_swarm.controllers.response`). The stimulus is local: how often the robot's
own camera has shown it items of the type over the last ``stimulus_window`` steps. No robot talks
to another and none knows anything global.

Foraging itself is the desert ant's (:mod:`epuck_swarm.controllers.desert_ant`): random-walk
exploration, path-integration site fidelity, homing to the carried kind's sink. That is the one
fidelity mechanism of the source that needs no communication, and it makes the comparison clean: the
threshold forager differs from the desert ant only by its task choice, and from the honey bee
by choosing its task from its own senses instead of by recruitment and rules 1-3.

The task choice: while unloaded and exploring or walking back to its site, every ``t_decide``
steps the robot considers the P task first, then the NP task, and takes up the first whose
response draw succeeds (P first: it is the prioritized kind; NP work is taken up only where
rubble is what the robot sees). A robot that changes type forgets its site, which was the old
type's, and explores.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Annotated, Any

import numpy as np
from numba import njit

from epuck_swarm.contract import ITEM_KINDS, Action, Controller, Kind, Perception
from epuck_swarm.registry import ControllerSpec
from epuck_swarm.state import Field, columns
from epuck_swarm.swarm import Commands, Senses, senses_tuple
from epuck_swarm.validation import above, at_least, between, check

from . import kernels
from .desert_ant import (
    CONTINUOUS_DEFAULTS,
    EXPLORE,
    LOCATE,
    DesertAnt,
    DesertAntParams,
    DesertAntProgram,
    State,
    ant_step,
)
from .response import Stimuli, response

_NOTHING = Kind.NOTHING
_P = Kind.P
_NP = Kind.NP

SECTION = "threshold"

#: The states in which a robot reconsiders its task: unloaded, and not committed to an item.
DECIDING = (State.EXPLORE, State.LOCATE)


@dataclass(frozen=True)
class ThresholdParams(DesertAntParams):
    """Parameters of the response-threshold forager (and of the desert ant it forages as).

    The desert ant's fields (random walk, t_load, t_forage, arrival_radius, home_by,
    pi_handover) keep its defaults and their evidence (:class:`DesertAntParams`). The
    threshold fields are unknown to any source; their defaults are the best trial of the
    tuner on the calibration world "uniform" (``designs/tuning/cal_uniform_threshold.toml``:
    Lambda = 100, p = 0.5, r = 0.5, tau(0) = 0.5, 3,000 steps, 20 trials), rounded. On fresh
    seeds it also beat the clustered world's best, on that world and in scenario B
    (docs/division-of-labour.md, "Tuning": mean E_P over the three worlds 0.400 against 0.389,
    and 0.310 for the starting values theta 0.2/0.5, spread 0.5, window 50, t_decide 10).

    Attributes:
        theta_p: the mean of the robots' P thresholds (stimulus units, [0, 1]). 0.06: one P
            sighting within the stimulus window (s_P about 0.15) is taken up with probability
            0.86. Every study whose best left the start put it low (0.06-0.19): P is worth
            taking up on any sign.
        theta_np: the mean of the robots' NP thresholds. 0.85: NP is taken up only where
            rubble has been in view most of the time (T_NP = 0.26 at s_NP = 0.5, 0.58 at 1),
            so a P forager keeps searching for P through scattered rubble.
        theta_spread: each robot's threshold for a type is drawn uniformly from
            theta (1 - spread) .. theta (1 + spread) at the start, from its own generator:
            the individual variation that lets some robots take a task up before others
            (Bonabeau et al. 1996). In [0, 1): a threshold never reaches 0. 0.35 (tuned).
        exponent: n, the steepness of the response. 2, Bonabeau et al.'s value (not tuned).
        stimulus_window: the time constant of the stimuli's moving average (steps). 6.5:
            every study whose best left the start chose 5-7 (from 5-500): the stimulus says
            what is in view now, about one camera range of walking (5 cells), not the history
            of the trip.
        t_decide: steps between two task decisions while the robot explores or walks to its
            site. With a decision every step, the response probability would be a rate per
            step and a robot would change type after a handful of sightings. 27 (tuned; the
            clustered world's best took 9, its E_P is within 0.01 on the uniform world).
    """

    theta_p: Annotated[float, between(0, 1)] = 0.06
    theta_np: Annotated[float, between(0, 1)] = 0.85
    theta_spread: Annotated[float, between(0, 1, high_open=True)] = 0.35
    exponent: Annotated[float, above(0)] = 2.0
    stimulus_window: Annotated[float, at_least(1, unit="steps")] = 6.5
    t_decide: Annotated[int, at_least(1, unit="steps")] = 27

    def __post_init__(self):
        check(self, SECTION)


class ThresholdForager(DesertAnt):
    """One response-threshold robot: a desert ant whose item type follows its stimuli.

    Attributes:
        theta: its thresholds, ``{Kind.P: theta_P, Kind.NP: theta_NP}``.
        stimuli: its stimuli s_P and s_NP.
        switches: how often it changed its item type.
    """

    #: One robot's state in a checkpoint: the desert ant's, and its thresholds, stimuli
    #: and task counters.
    CHECKPOINT_STATE = (
        *DesertAnt.CHECKPOINT_STATE,
        Field("theta", "float64", (2,)),
        Field("stimuli_p", "float64", attr="stimuli.p"),
        Field("stimuli_np", "float64", attr="stimuli.np"),
        Field("since_decision", "int64", attr="_since_decision"),
        Field("switches", "int64"),
    )
    _CUSTOM = (*DesertAnt._CUSTOM, "theta")

    def __init__(self, params: ThresholdParams, rng: np.random.Generator, item_type: Kind):
        super().__init__(params, rng, item_type)
        self.params: ThresholdParams = params
        spread = params.theta_spread
        self.theta = {
            kind: mean * (1.0 + spread * (2.0 * self.draw() - 1.0))
            for kind, mean in ((_P, params.theta_p), (_NP, params.theta_np))
        }
        self.stimuli = Stimuli(params.stimulus_window)
        self.switches = 0
        self._since_decision = 0

    def checkpoint_state(self) -> dict[str, Any]:
        """The declared fields (``CHECKPOINT_STATE``)."""
        return {**super().checkpoint_state(), "theta": [self.theta[k] for k in ITEM_KINDS]}

    def restore_state(self, values: dict[str, Any]) -> None:
        """Lay a checkpoint's fields over this fresh robot."""
        super().restore_state(values)
        self.theta = dict(zip(ITEM_KINDS, (float(t) for t in values["theta"]), strict=True))

    def act(self, p: Perception) -> Action:
        """Sense the stimuli, perhaps choose a task, then forage as a desert ant."""
        self.stimuli.sense(p)
        if p.carrying == _NOTHING and self._state in DECIDING:
            self._since_decision += 1
            if self._since_decision >= self.params.t_decide:
                self._since_decision = 0
                self._decide()
        return super().act(p)

    def _decide(self) -> None:
        """Take up P, else NP, with each one's response probability; else keep the type."""
        prm = self.params
        for kind in (_P, _NP):
            if self.draw() < response(self.stimuli.of(kind), self.theta[kind], prm.exponent):
                if kind != self.item_type:
                    self.item_type = kind
                    self.site = None  # the old type's site; locate now explores
                    self.switches += 1
                return


@dataclass(frozen=True)
class SwarmOf:
    """``build_swarm`` of a threshold forager class (picklable, as a spec's parts are).

    Every robot explores from next to the sinks with its tau(0) type; the fixed and the
    learning forager differ only in their class.

    Attributes:
        forager: the robot class, built as ``forager(params, rng, item_type)``.
    """

    forager: type[ThresholdForager]

    def __call__(
        self, params: ThresholdParams, item_types: list[Kind], rngs: list[np.random.Generator]
    ) -> list[Controller]:
        """One robot per initial item type and generator."""
        return [self.forager(params, rng, kind) for kind, rng in zip(item_types, rngs, strict=True)]


build_swarm = SwarmOf(ThresholdForager)


def swarm_measures(swarm: Sequence[Any]) -> dict[str, float]:
    """A run's task switching and its robots' thresholds at the end.

    ``theta_P_mean`` and ``theta_NP_mean`` are over every robot; ``theta_P_of_P`` is the mean
    P threshold of the robots foraging P at the end (with learning, specialists have the low
    ones).
    """
    if not swarm:
        return {}
    p_foragers = [r.theta[_P] for r in swarm if r.item_type == _P]
    return {
        "switches": sum(r.switches for r in swarm),
        "theta_P_mean": float(np.mean([r.theta[_P] for r in swarm])),
        "theta_NP_mean": float(np.mean([r.theta[_NP] for r in swarm])),
        "theta_P_of_P": float(np.mean(p_foragers)) if p_foragers else float("nan"),
    }


# --------------------------------------------------------------------------- swarm path
@njit(cache=True, nogil=True)
def _response(stimulus, threshold, exponent):  # pragma: no cover
    """``response.response`` compiled."""
    if stimulus <= 0.0:
        return 0.0
    s = stimulus**exponent
    return s / (s + threshold**exponent)


@njit(cache=True, nogil=True)
def _decide(alive, ant, prm, sn, cm, buf, pos, thr, tprm, learn):  # pragma: no cover
    """:meth:`ThresholdForager.act` (and the learning forager's) for every robot.

    ``thr``: (theta (n, 2), stimuli (n, 2), since, switches); ``tprm``: (rate, t_decide,
    exponent, xi, phi, theta_min, theta_max); ``learn``: the learning forager.
    """
    state, item_type = ant[0], ant[1]
    has_site = ant[7]
    theta, stim, since, switches = thr
    rate, t_decide, exponent, xi, phi, low, high = tprm
    cam_kind, cam_count, carrying = sn[3], sn[6], sn[9]
    for i in range(alive.shape[0]):
        if not alive[i]:
            continue
        if learn:  # learn from the type foraged this step (response.learned)
            doing = item_type[i]
            for k in range(2):
                t = theta[i, k] - xi if k + 1 == doing else theta[i, k] + phi
                theta[i, k] = low if t < low else high if t > high else t
        seen_p = 0.0
        seen_np = 0.0
        for q in range(cam_count[i]):
            kd = cam_kind[i, q]
            if kd == kernels.P:
                seen_p = 1.0
            elif kd == kernels.NP:
                seen_np = 1.0
        stim[i, 0] += (seen_p - stim[i, 0]) * rate
        stim[i, 1] += (seen_np - stim[i, 1]) * rate
        st = state[i]
        if carrying[i] == 0 and (st == EXPLORE or st == LOCATE):
            since[i] += 1
            if since[i] >= t_decide:
                since[i] = 0
                for k in range(2):  # P first, then NP
                    if kernels.draw(buf, pos, i) < _response(stim[i, k], theta[i, k], exponent):
                        if k + 1 != item_type[i]:
                            item_type[i] = k + 1
                            has_site[i] = False  # the old type's site
                            switches[i] += 1
                        break
        ant_step(i, ant, prm, sn, cm, buf, pos)


class ThresholdProgram(DesertAntProgram):
    """The threshold foragers on the swarm path (:class:`ThresholdForager`'s columns)."""

    DRAWS_PER_STEP = 4  # a walk leg and a task decision
    LEARN = False
    CHECKPOINT_STATE = (
        *DesertAntProgram.CHECKPOINT_STATE,
        *columns("float64", "theta", "stimuli", shape=(2,)),
        *columns("int64", "since_decision", "switches"),
    )

    def __init__(self, params: Any, item_types: list[Kind], rngs: list[np.random.Generator]):
        super().__init__(params, item_types, rngs)
        n = self.n
        spread = params.theta_spread
        self.theta = np.zeros((n, 2))
        for i in range(n):  # ThresholdForager.__init__'s two draws, P first
            for k, mean in enumerate((params.theta_p, params.theta_np)):
                self.theta[i, k] = mean * (1.0 + spread * (2.0 * self.draws.take(i) - 1.0))
        if self.LEARN:
            low, high = params.theta_min, params.theta_max
            for i in range(n):
                for k in range(2):
                    self.theta[i, k] = min(max(float(self.theta[i, k]), low), high)
        self.stimuli = np.zeros((n, 2))
        self.since_decision = np.zeros(n, dtype=np.int64)
        self.switches = np.zeros(n, dtype=np.int64)

    def decide(self, s: Senses) -> Commands:
        """Every robot's step (:func:`_decide`)."""
        p = self.params
        c = Commands(self.n)
        learn = (
            (float(p.xi), float(p.phi), float(p.theta_min), float(p.theta_max))
            if self.LEARN
            else (0.0, 0.0, 0.0, 0.0)
        )
        _decide(
            s.alive, self.ant_columns(), self.ant_params(), senses_tuple(s), c.columns(),
            self.draws.buffer, self.draws.pos,
            (self.theta, self.stimuli, self.since_decision, self.switches),
            (1.0 / p.stimulus_window, int(p.t_decide), float(p.exponent), *learn), self.LEARN,
        )  # fmt: skip
        return c

    def measures(self) -> dict[str, float]:
        """:func:`swarm_measures` from the columns."""
        if not self.n:
            return {}
        p_foragers = self.theta[self.item_type == int(_P), 0].tolist()
        return {
            "switches": int(self.switches.sum()),
            "theta_P_mean": float(np.mean(self.theta[:, 0].tolist())),
            "theta_NP_mean": float(np.mean(self.theta[:, 1].tolist())),
            "theta_P_of_P": float(np.mean(p_foragers)) if p_foragers else float("nan"),
        }


def spec(
    section: str,
    params_type: type,
    forager: type[ThresholdForager],
    program: type[ThresholdProgram] | None = None,
) -> ControllerSpec:
    """The ControllerSpec of a threshold forager class.

    The desert ant's states, the forager's one role, the desert ant's defaults on the body
    and the thresholds' run measures: the same for the fixed and the learning forager.
    """
    return ControllerSpec(
        section,
        params_type,
        SwarmOf(forager),
        swarm_measures,
        states=tuple(s.value for s in State),
        roles=(forager.role,),
        backend_defaults={"continuous": CONTINUOUS_DEFAULTS},
        program=program,
    )


SPEC = spec(SECTION, ThresholdParams, ThresholdForager, ThresholdProgram)
