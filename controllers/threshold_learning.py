"""The response-threshold forager with learned thresholds (Theraulaz et al. 1998).

The forager of :mod:`epuck_swarm.controllers.threshold`, whose thresholds change as it works: every
step, the threshold of the type it forages falls by xi and the other type's rises by phi, within
[theta_min, theta_max]. A robot that has done P work for a while takes P up at a weaker
stimulus and NP only at a stronger one: it specialises, and the swarm's allocation keeps a
memory of where the work was. Everything else (stimuli, decisions, foraging) is the fixed
threshold forager's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

import numpy as np

from epuck_swarm.contract import Action, Kind, Perception
from epuck_swarm.errors import ConfigError
from epuck_swarm.validation import above, between, check

from .response import learned
from .threshold import ThresholdForager, ThresholdParams, ThresholdProgram, spec

_P = Kind.P
_NP = Kind.NP

SECTION = "threshold_learning"


@dataclass(frozen=True)
class ThresholdLearningParams(ThresholdParams):
    """Parameters of the learning threshold forager (and of :class:`ThresholdParams`).

    Theraulaz et al. (1998) learn in continuous time; here per step, and since a robot always
    forages one of the two types, one threshold falls while the other rises every step. The
    thresholds, stimuli and decisions keep the fixed forager's tuned defaults; xi and phi are
    the best trial of the tuner with those fixed (``designs/tuning/
    cal_uniform_threshold_learning_rates.toml``, 16 trials over 1e-5..1e-2 each), rounded.
    The landscape is flat on that world (E_P 0.42-0.44 on the tuning seeds over every trial;
    the starting rates, xi = 1e-3 and phi = 5e-4, 0.432) and the best rates are small: over a
    3,000-step run they move a threshold by 0.1-0.2. On fresh seeds the tuned rates score
    0.427 there, 0.511 on the clustered world and 0.247 in scenario B's first 3,000 steps.
    The starting rates with the same thresholds score 0.064 there: after the rubble phase the
    mean theta_P has climbed to 0.91 and theta_NP fallen to 0.065, so the swarm, specialised
    on NP, no longer takes P up when it comes into view (docs/division-of-labour.md,
    "Tuning").

    Attributes:
        xi: how much the threshold of the type being foraged falls per step. 3.7e-5.
        phi: how much the other type's threshold rises per step. 6.0e-5.
        theta_min: the lowest a threshold can learn to (stimulus units). 0.02: below the
            fixed forager's lowest draw (0.06 x 0.65 = 0.039), so a P specialist can still
            go lower; not tuned.
        theta_max: the highest a threshold can learn to. 1: a threshold of 1 still responds
            to a stimulus of 1 with probability 1/2, so no robot loses a task for good; not
            tuned.
    """

    xi: Annotated[float, between(0, 1)] = 3.7e-5
    phi: Annotated[float, between(0, 1)] = 6.0e-5
    theta_min: Annotated[float, between(0, 1)] = 0.02
    theta_max: Annotated[float, above(0)] = 1.0

    def __post_init__(self):
        check(self, SECTION)
        if self.theta_min > self.theta_max:
            raise ConfigError(
                f"{SECTION}.theta_min", self.theta_min, f"a number <= theta_max ({self.theta_max})"
            )


class LearningThresholdForager(ThresholdForager):
    """One robot whose thresholds learn from the work it does."""

    def __init__(self, params: ThresholdLearningParams, rng: np.random.Generator, item_type: Kind):
        super().__init__(params, rng, item_type)
        self.params: ThresholdLearningParams = params
        low, high = params.theta_min, params.theta_max
        self.theta = {kind: min(max(t, low), high) for kind, t in self.theta.items()}

    def act(self, p: Perception) -> Action:
        """Learn from the type foraged this step, then act as the fixed-threshold forager."""
        prm = self.params
        theta, doing = self.theta, self.item_type
        for kind in (_P, _NP):
            theta[kind] = learned(
                theta[kind], kind == doing, prm.xi, prm.phi, prm.theta_min, prm.theta_max
            )
        return super().act(p)


class LearningThresholdProgram(ThresholdProgram):
    """The learning threshold foragers on the swarm path."""

    LEARN = True


SPEC = spec(SECTION, ThresholdLearningParams, LearningThresholdForager, LearningThresholdProgram)
