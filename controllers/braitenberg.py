"""A Braitenberg obstacle avoider: an e-puck program, written on wheel speeds and raw counts.

The example of a controller written the way e-puck programmers write one: it reads the
infrared sensors' raw counts (``Perception.proximity_raw``, with ``sensors.model = epuck``)
and sets the two wheel speeds itself (``contract.wheels``), with no heading controller and no
flocking attractors in between. It forages nothing: each robot wanders, and turns away from
whatever its front sensors see, the nearer the harder. It runs on the continuous backend
only (``ControllerSpec.backends``).

Each sensor j at bearing b_j contributes its activation a_j (its count above the ambient
level, as a fraction of the range above it) weighted by how far forward it looks,
f_j = (1 + cos b_j) / 2. The front load F = sum a_j f_j slows both wheels; the side load
S = sum a_j f_j sin b_j (positive: something on the left) turns the robot away from it, plus
``bias`` x F so that an obstacle dead ahead, which loads both sides alike, is turned from
clockwise rather than driven into.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated

import numpy as np
from numba import njit

from epuck_swarm.contract import Action, Controller, Kind, Perception, wheels
from epuck_swarm.errors import ConfigError
from epuck_swarm.registry import ControllerSpec, Need
from epuck_swarm.swarm import Commands, Senses, SwarmProgram
from epuck_swarm.validation import above, at_least, between, check

SECTION = "braitenberg"


@dataclass(frozen=True)
class BraitenbergParams:
    """The avoider's wheel gains, in the e-puck's units.

    Attributes:
        cruise: both wheels' speed with nothing in sight (rad/s). 4.88: the continuous
            body's cruise speed (0.1 m/s, ``physics.cruise_speed``) on 0.0205 m wheels.
        ambient: the count below which a sensor sees nothing (ADC counts). 80: the
            e-puck's sensor reads 67 with nothing within 7 cm, and its noise there has a
            relative standard deviation of 4.9 %, so 80 is 4 standard deviations above it
            (``config.EPUCK_IR_TABLE``); it first reads 80 at about 6.6 cm.
        full_scale: the count of a touching obstacle (ADC counts): the 12-bit ADC's 4095.
            With the source's linear sensors the raw readings are k in [0, 1]: set
            ``ambient = 0`` and ``full_scale = 1`` (then the run keeps those sensors; their
            range of 5 body lengths makes the avoider brake at most of what it sees).
        turn_gain: wheel-speed difference per unit of side load (rad/s). 6: a single front
            sensor at its full activation turns the robot at about its cruise speed.
        brake: how much the front load slows both wheels (per unit of load). 1: a touching
            obstacle dead ahead stops the forward motion; the turn goes on.
        bias: the share of the front load that turns the robot clockwise whatever the side
            load. 0.3: enough to leave a head-on obstacle, small against a side's pull.
    """

    cruise: Annotated[float, between(0, 6.28, unit="rad/s")] = 4.88
    ambient: Annotated[float, at_least(0, unit="counts")] = 80.0
    full_scale: Annotated[float, above(0, unit="counts")] = 4095.0
    turn_gain: Annotated[float, at_least(0, unit="rad/s")] = 6.0
    brake: Annotated[float, at_least(0)] = 1.0
    bias: Annotated[float, between(0, 1)] = 0.3

    def __post_init__(self):
        check(self, SECTION)
        if self.full_scale <= self.ambient:
            raise ConfigError(
                f"{SECTION}.full_scale",
                self.full_scale,
                f"a count above ambient ({self.ambient:g})",
            )


class Braitenberg:
    """One avoider: the two wheel speeds are a fixed function of the raw counts."""

    state = "wander"
    role = "avoider"
    #: Its wheels are a fixed function of this step's counts: nothing to save.
    CHECKPOINT_STATE = ()

    def __init__(self, params: BraitenbergParams, item_type: Kind):
        self.params = params
        self.item_type = item_type  # never acted on: it forages nothing

    def act(self, p: Perception) -> Action:
        """This step's wheel speeds."""
        left, right = self.wheel_speeds(p)
        return wheels(left, right)

    def wheel_speeds(self, p: Perception) -> tuple[float, float]:
        """Left and right wheel speeds (rad/s) for the raw counts of ``p``."""
        q = self.params
        span = q.full_scale - q.ambient
        front = side = 0.0
        for b, raw in zip(p.proximity_bearings, p.proximity_raw, strict=True):
            a = min(max((raw - q.ambient) / span, 0.0), 1.0)
            if a:
                f = a * (1.0 + math.cos(b)) / 2.0
                front += f
                side += f * math.sin(b)
        turn = q.turn_gain * (side + q.bias * front)
        forward = q.cruise * max(0.0, 1.0 - q.brake * front)
        return forward + turn, forward - turn


def build_swarm(
    params: BraitenbergParams, item_types: list[Kind], rngs: list[np.random.Generator]
) -> list[Controller]:
    """A swarm of avoiders (deterministic: they draw nothing)."""
    return [Braitenberg(params, kind) for kind in item_types]


@njit(cache=True, nogil=True)
def _decide(alive, raw, bearings, prm, wheeled, wheel):  # pragma: no cover
    """:meth:`Braitenberg.wheel_speeds` for every robot (Python's ``min``/``max`` spelt out)."""
    cruise, ambient, span, gain, brake, bias = prm
    for i in range(alive.shape[0]):
        if not alive[i]:
            continue
        front = 0.0
        side = 0.0
        for j in range(raw.shape[1]):
            v = (raw[i, j] - ambient) / span
            a = 0.0 if 0.0 > v else v
            a = 1.0 if 1.0 < a else a
            if a != 0.0:
                f = a * (1.0 + math.cos(bearings[j])) / 2.0
                front += f
                side += f * math.sin(bearings[j])
        turn = gain * (side + bias * front)
        m = 1.0 - brake * front
        forward = cruise * (m if m > 0.0 else 0.0)
        wheeled[i] = True
        wheel[i, 0] = forward + turn
        wheel[i, 1] = forward - turn


class BraitenbergProgram(SwarmProgram):
    """The avoiders on the swarm path: wheel speeds as columns, no state of their own."""

    STATES = (Braitenberg.state,)
    ROLES = (Braitenberg.role,)

    def __init__(
        self, params: BraitenbergParams, item_types: list[Kind], rngs: list[np.random.Generator]
    ):
        super().__init__(item_types, rngs)
        self.params = params

    def decide(self, s: Senses) -> Commands:
        """Every robot's wheel speeds (:func:`_decide`)."""
        q = self.params
        c = Commands(self.n)
        prm = (q.cruise, q.ambient, q.full_scale - q.ambient, q.turn_gain, q.brake, q.bias)
        _decide(s.alive, s.proximity_raw, s.bearings, prm, c.wheeled, c.wheels)
        return c


def reads_linear_readings(params: BraitenbergParams) -> bool:
    """Whether the gains are scaled to the source's readings k in [0, 1], not ADC counts."""
    return params.full_scale <= 1.0


SPEC = ControllerSpec(
    SECTION,
    BraitenbergParams,
    build_swarm,
    states=(Braitenberg.state,),
    roles=(Braitenberg.role,),
    backends=("continuous",),
    program=BraitenbergProgram,
    needs=(
        # Its gains are in ADC counts: on the source's linear sensors (k in [0, 1], under
        # the 80-count ambient level) every sensor reads "nothing" and the robots drive
        # into what they see. Lambda = 30, 300 steps, seed 0: stuck share 0.967 on the
        # source's sensors, 0.166 on the e-puck's (tests/test_needs.py).
        Need("sensors.model", "epuck", "raw infrared counts", met_by=reads_linear_readings),
    ),
)
