"""Webots e-puck controller scripts, run unchanged on every robot of the swarm.

``--webots SCRIPT.py`` (or ``--algorithm webots --param webots.script=SCRIPT.py``) runs a
Python controller written against Webots' ``controller`` module on each robot, one
instance per robot, all in lockstep, one basic time step per physics tick
(:mod:`epuck_swarm.webots`, docs/webots.md). The parameters are
:class:`~epuck_swarm.webots.params.WebotsParams`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from epuck_swarm.registry import ControllerSpec
from epuck_swarm.webots.params import SECTION, WebotsParams, engine_needs, provenance
from epuck_swarm.webots.runtime import ScriptRobot, build


def _measures(controllers: Sequence[Any]) -> dict[str, Any]:
    """How many robots' scripts faulted, and how many stopped before the run's end in all.

    Which script made the run, its path and SHA-256, is in the run's configuration
    (``webots.script``, ``webots.script_sha256``).
    """
    robots = [c for c in controllers if isinstance(c, ScriptRobot)]
    return {
        "webots_faults": sum(r.link.fault_line is not None for r in robots),
        "webots_stopped": sum(r.link.stopped is not None for r in robots),
    }


def _observers(controllers: Sequence[Any]) -> list[Any]:
    robots = [c for c in controllers if isinstance(c, ScriptRobot)]
    return [robots[0].swarm] if robots else []


SPEC = ControllerSpec(
    SECTION,
    WebotsParams,
    build,
    measures=_measures,
    states=("running", "stopped"),
    roles=(ScriptRobot.role,),
    message_type=tuple,
    backends=("continuous",),
    senses=("camera_image", "range", "floor", "motion", "wheels"),
    decides="tick",
    engine=engine_needs,
    observers=_observers,
    checkpoints=False,
    provenance=provenance,
)
