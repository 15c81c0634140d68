"""What one frame shows: a copy of the trial's observable state at one step (numpy only).

A snapshot reads only the :class:`~epuck_swarm.backends.Backend` protocol (poses, carried
items, the item lattice, the ledger) and each controller's ``state`` and ``item_type``, the
same things the Rerun observer reads, so both backends are drawn alike and drawing cannot
change the run.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..contract import Kind
from ..recorder import DESTROYED
from ..viz.scene import lit_leds

if TYPE_CHECKING:
    from ..trial import Trial


@dataclass(frozen=True)
class Snapshot:
    """The observable state of a trial after ``t`` steps.

    Attributes:
        t: steps done.
        steps: the run's length in steps.
        tau: tau(t) over the robots not destroyed.
        E_P: P items delivered so far / P items in the world (NaN with none).
        E_NP: the same for NP.
        lattice: ``(size, size)`` Kind values of the items still on the lattice.
        xy: ``(n, 2)`` true robot positions (cells).
        heading: ``(n,)`` true headings (rad).
        carried: ``(n,)`` Kind value each robot carries (0 for none).
        states: each robot's state name.
        leds: ``(m, 2)`` positions (cells) and ``led_colors`` ``(m, 3)`` RGB of the lit LEDs
            of robots that have LEDs (a Webots script's, ``viz.scene.lit_leds``).
        led_colors: their colours.
    """

    t: int
    steps: int
    tau: float
    E_P: float
    E_NP: float
    lattice: np.ndarray
    xy: np.ndarray
    heading: np.ndarray
    carried: np.ndarray
    states: tuple[str, ...]
    leds: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), dtype=np.float32))
    led_colors: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), dtype=np.uint8))

    @classmethod
    def of(cls, trial: Trial) -> Snapshot:
        """Copy what a frame needs from ``trial`` (nothing of the trial is changed)."""
        pose = np.array(trial.backend.poses(), dtype=float)
        led = trial.backend.ledger
        lights, light_colors = lit_leds(trial.controllers, pose[:, :2], pose[:, 2])
        return cls(
            t=trial.t,
            steps=trial.plan.steps,
            tau=trial.tau,
            E_P=led.efficiency(Kind.P),
            E_NP=led.efficiency(Kind.NP),
            lattice=np.array(trial.backend.lattice(), copy=True),
            xy=pose[:, :2],
            heading=pose[:, 2],
            carried=np.array(trial.backend.carried(), copy=True),
            states=tuple(c.state for c in trial.controllers),
            leds=lights,
            led_colors=light_colors,
        )


def declared_states(controllers: Sequence[Any]) -> list[str]:
    """The state names of a swarm's controllers, in the order their classes declare them.

    Every controller built on :class:`~epuck_swarm.statemachine.StateMachine` declares its
    states (the keys of its handler table); giving each its colour from that order keeps a
    state's colour the same in every frame and every run of an algorithm, and lets the
    legend list all states from the first frame. States a controller does not declare
    (a destroyed robot's) come after, in the order they are first seen.

    Args:
        controllers: the swarm's controllers.
    """
    names: dict[str, None] = {}
    # a swarm program's robot views declare their program's states (``SwarmProgram.STATES``)
    for kind in dict.fromkeys(getattr(c, "declares", type(c)) for c in controllers):
        for state in getattr(kind, "handlers", None) or getattr(kind, "STATES", None) or ():
            names.setdefault(str(getattr(state, "value", state)), None)
    return list(names)


def state_order(controllers: Sequence[Any], faults: bool) -> list[str]:
    """:func:`declared_states`, plus ``destroyed`` when robots may be destroyed."""
    order = declared_states(controllers)
    if faults and DESTROYED not in order:
        order.append(DESTROYED)
    return order
