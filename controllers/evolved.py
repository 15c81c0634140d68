"""The evolved forager: a small neural network, the same for every robot, read from a file.

Each step the robot's Perception becomes an observation vector by the network's own
:class:`~epuck_swarm.observation.Encoding` (the mapping the learning environments use), the
network (:class:`~epuck_swarm.policy.Network`) turns it into an action vector, and
:func:`~epuck_swarm.observation.decode` into an Action. There are no states, no memory and no
random draws: what the robot does is a fixed function of what it senses now.

The weights come from ``python -m epuck_swarm.analysis.evolve`` (CMA-ES over the network's
weights, docs/learning.md), as a ``NAME.npz`` + ``NAME.json`` pair named by
``--param evolved.weights=NAME.npz``. Without it (``shipped``), the forager evolved for
docs/learning.md, shipped beside this module, runs.

Backends: a network whose outputs are wheel speeds (action form ``wheels``, what ``evolve``
trains by default) drives its wheels itself and runs on the continuous backend only; one of
the ``heading`` form (``evolve --action heading``) asks for headings as the built-in
controllers do and runs on both (``ControllerSpec.backends_for``).
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import numpy as np

from epuck_swarm.contract import Action, Controller, Kind, Perception
from epuck_swarm.observation import decode
from epuck_swarm.policy import Network
from epuck_swarm.registry import ControllerSpec
from epuck_swarm.validation import FILE, check

SECTION = "evolved"
#: The forager evolved for docs/learning.md on the grid (heading form), shipped with the
#: package.
SHIPPED = Path(__file__).with_name("evolved_forager.npz")
#: The ``weights`` value that names it.
DEFAULT = "shipped"
#: The forager evolved on the continuous body (wheels form), shipped beside it: the grid's
#: network does not carry over to the body (its robots are stuck 92 % of a run there,
#: docs/learning.md), so a continuous run takes this one unless told otherwise.
SHIPPED_CONTINUOUS = Path(__file__).with_name("evolved_forager_continuous.npz")
#: The ``weights`` value that names it: the continuous backend's default.
DEFAULT_CONTINUOUS = "shipped-continuous"
#: Each shipped name's file.
_SHIPPED = {DEFAULT: SHIPPED, "": SHIPPED, DEFAULT_CONTINUOUS: SHIPPED_CONTINUOUS}


@dataclass(frozen=True)
class EvolvedParams:
    """The evolved forager's one parameter.

    Attributes:
        weights: the network file (``NAME.npz``, with ``NAME.json`` beside it) written by
            ``python -m epuck_swarm.analysis.evolve``; ``shipped`` (:data:`DEFAULT`): the
            forager evolved on the grid for docs/learning.md
            (``controllers/evolved_forager.npz``); ``shipped-continuous``: the one evolved
            on the continuous body (``controllers/evolved_forager_continuous.npz``), the
            continuous backend's default.
    """

    weights: Annotated[str, FILE] = "shipped"

    def __post_init__(self):
        check(self, SECTION)
        if self.weights not in _SHIPPED:
            network(self.weights)  # a missing or malformed file is refused here


def network(weights: str = DEFAULT) -> Network:
    """The network of a ``weights`` parameter (read once per file version)."""
    path = _SHIPPED.get(weights) or Path(weights)
    try:
        stamp = os.stat(path.with_suffix(".npz")).st_mtime_ns
    except OSError:
        stamp = 0
    return _read(str(path), stamp)


@functools.lru_cache(maxsize=16)
def _read(path: str, stamp: int) -> Network:
    return Network.load(path, f"{SECTION}.weights")


class Evolved:
    """One robot of the evolved swarm."""

    state = "sense-act"
    role = "forager"
    #: Its action is the network's of this step's senses: nothing to save in a checkpoint.
    CHECKPOINT_STATE = ()

    def __init__(self, net: Network, item_type: Kind):
        self.net = net
        self.item_type = item_type  # never acted on: the network picks what to grip
        self._encode = net.encoding.encode_one
        self._form = net.form

    def act(self, p: Perception) -> Action:
        """The network's action for what the robot senses now."""
        return decode(self._form, self.net(self._encode(p)))


def build_swarm(
    params: EvolvedParams, item_types: list[Kind], rngs: list[np.random.Generator]
) -> list[Controller]:
    """Every robot runs the same network (deterministic: it draws nothing)."""
    net = network(params.weights)
    return [Evolved(net, kind) for kind in item_types]


def backends_for(params: EvolvedParams) -> tuple[str, ...] | None:
    """Continuous only for a network that drives its wheels; every backend otherwise."""
    return ("continuous",) if network(params.weights).form == "wheels" else None


SPEC = ControllerSpec(
    SECTION,
    EvolvedParams,
    build_swarm,
    states=(Evolved.state,),
    roles=(Evolved.role,),
    backends_for=backends_for,
    backend_defaults={"continuous": {"weights": DEFAULT_CONTINUOUS}},
)
