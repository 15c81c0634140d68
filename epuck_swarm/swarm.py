"""The swarm path through a step: senses as arrays, a compiled decision, commands as columns.

A built-in algorithm brings a :class:`SwarmProgram` (``ControllerSpec.program``): its robots'
state held as arrays, and a ``decide`` that maps one compiled function of one robot's
record over the whole swarm. A step on this path is

    senses = backend.sense_arrays()       # Senses: every sensor of every robot, arrays
    commands = program.decide(senses)     # Commands: one column per Action field
    backend.step_columns(commands)        # grips, releases, broadcasts, motion

with no Python object per robot. The per-robot path (``Controller.act(Perception) ->
Action``) stays for every controller without a program and for hand-built tests; both give
the same trace for the built-ins (``tests/test_swarm_path.py``, ``tests/test_trace_hashes.py``).

What a swarm program must provide (docs/controllers.md, "Two paths"):

- ``STATES`` and ``ROLES``: the names its robots report, in code order;
- the columns ``state``, ``role`` (codes into those names) and ``item_type`` (Kind values),
  and ``destroyed`` (set by :meth:`SwarmProgram.disable`);
- ``decide(senses) -> Commands``, drawing every random number of robot i from
  ``self.draws`` row i in the order the per-robot controller draws them;
- ``measures()`` (the run totals its spec declares) and, when its spec has
  ``FaultHooks.make_faulty``, ``make_faulty(i)``;
- ``CHECKPOINT_STATE``: the fields a checkpoint saves (``epuck_swarm.state``): the base
  class's (the columns above and the draws) and one per column of its own, most often
  ``*state.columns(dtype, name, ...)``.
"""

from __future__ import annotations

import abc
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from .contract import STOP, Action, Kind, Perception
from .state import GENERATOR, N_ROBOTS, Field, columns

#: The state and role a destroyed robot reports (``faults.DESTROYED``).
DESTROYED = "destroyed"


@dataclass
class Senses:
    """Every robot's sensor snapshot of one step, as arrays (a Perception per row).

    Row i holds what ``Perception`` i would: the same values, the same order. Lengths in
    cells, angles in radians; kinds are :class:`~epuck_swarm.contract.Kind` values.

    Attributes:
        proximity: ``(n, s)`` k_j; ``proximity_kinds`` ``(n, s)``; ``proximity_raw``
            ``(n, s)`` (k itself with linear sensors); ``bearings`` ``(s,)``.
        cam_kind: ``(n, d)`` the camera's detections nearest first, ``cam_bearing`` and
            ``cam_distance`` likewise, ``cam_count`` ``(n,)`` how many of each row are real.
        loadable: ``(n, 2)`` whether a P, an NP item is in the gripper's reach.
        beacons: ``(n, 2, 3)`` the P and the NP sink's bearing, distance and at-sink (0/1).
        carrying: ``(n,)``; ``position`` ``(n, 2)`` and ``heading`` ``(n,)`` (PI).
        msg_start: ``(n + 1,)`` robot i heard messages ``msg_start[i]:msg_start[i + 1]``
            (in sender order): ``msg_bearing``, ``msg_distance`` ``(m,)`` and
            ``msg_payload`` ``(m, k)`` (the program's own payload columns).
        alive: ``(n,)`` False for a destroyed robot (its row is not to be acted on).
    """

    proximity: np.ndarray
    proximity_kinds: np.ndarray
    proximity_raw: np.ndarray
    bearings: np.ndarray
    cam_kind: np.ndarray
    cam_bearing: np.ndarray
    cam_distance: np.ndarray
    cam_count: np.ndarray
    loadable: np.ndarray
    beacons: np.ndarray
    carrying: np.ndarray
    position: np.ndarray
    heading: np.ndarray
    msg_start: np.ndarray
    msg_bearing: np.ndarray
    msg_distance: np.ndarray
    msg_payload: np.ndarray
    alive: np.ndarray


def senses_tuple(s: Senses) -> tuple[np.ndarray, ...]:
    """The senses a foraging kernel reads, in the order ``controllers.kernels`` expects."""
    return (
        s.proximity,
        s.proximity_kinds,
        s.bearings,
        s.cam_kind,
        s.cam_bearing,
        s.cam_distance,
        s.cam_count,
        s.loadable,
        s.beacons,
        s.carrying,
        s.position,
        s.heading,
    )


class Commands:
    """One step's actions as columns (an Action per row; see :class:`~.contract.Action`).

    ``heading`` is NaN for a robot that stops (``Action.heading`` None), ``target`` inf for
    no target; ``wheeled`` marks robots driven by ``wheels``; ``broadcast`` those that send
    their ``payload`` row.
    """

    __slots__ = (
        "heading",
        "speed",
        "avoid",
        "grip",
        "release",
        "target",
        "wheeled",
        "wheels",
        "broadcast",
        "payload",
    )

    def __init__(self, n: int, payload_width: int = 0):
        self.heading = np.full(n, np.nan)
        self.speed = np.ones(n)
        self.avoid = np.ones(n, dtype=np.bool_)
        self.grip = np.zeros(n, dtype=np.int64)
        self.release = np.zeros(n, dtype=np.bool_)
        self.target = np.full(n, np.inf)
        self.wheeled = np.zeros(n, dtype=np.bool_)
        self.wheels = np.zeros((n, 2))
        self.broadcast = np.zeros(n, dtype=np.bool_)
        self.payload = np.zeros((n, payload_width))

    def __len__(self) -> int:
        return int(self.heading.shape[0])

    @classmethod
    def of(cls, actions: Sequence[Action], payload: Callable[[Any], Sequence[float]] | None):
        """The columns of a list of Actions (``payload`` turns a broadcast into floats)."""
        n = len(actions)
        out = cls(n, 0)
        if not n:
            return out
        heading, speed, avoid, grip, release, broadcast, target, wheels = zip(*actions, strict=True)
        out.heading = np.array([np.nan if h is None else h for h in heading], dtype=np.float64)
        out.speed = np.array(speed, dtype=np.float64)
        out.avoid = np.array(avoid, dtype=np.bool_)
        out.grip = np.array(grip, dtype=np.int64)
        out.release = np.array(release, dtype=np.bool_)
        out.target = np.array([np.inf if t is None else t for t in target], dtype=np.float64)
        out.wheeled = np.array([w is not None for w in wheels], dtype=np.bool_)
        out.wheels = np.array([(0.0, 0.0) if w is None else w for w in wheels], dtype=np.float64)
        out.broadcast = np.array([b is not None for b in broadcast], dtype=np.bool_)
        if payload is not None and out.broadcast.any():
            rows = [payload(b) if b is not None else None for b in broadcast]
            width = len(next(r for r in rows if r is not None))
            out.payload = np.array(
                [r if r is not None else [0.0] * width for r in rows], dtype=np.float64
            )
        return out

    def columns(self) -> tuple[np.ndarray, ...]:
        """``(heading, avoid, grip, release, target)``: what a foraging kernel writes."""
        return (self.heading, self.avoid, self.grip, self.release, self.target)

    def asked_to_move(self) -> np.ndarray:
        """``(n,)`` robots that asked to move: a heading and a speed > 0, or wheel speeds."""
        head = ~np.isnan(self.heading) & (self.speed > 0)
        return head | (self.wheeled & (self.wheels != 0.0).any(axis=1))

    def action(self, i: int, payload: Callable[[np.ndarray], Any] | None = None) -> Action:
        """Row ``i`` as an Action (for tests and for observers that want one)."""
        h = float(self.heading[i])
        return Action(
            heading=None if math.isnan(h) else h,
            speed=float(self.speed[i]),
            avoid=bool(self.avoid[i]),
            grip=Kind(int(self.grip[i])),
            release=bool(self.release[i]),
            broadcast=(payload(self.payload[i]) if payload else tuple(self.payload[i].tolist()))
            if self.broadcast[i]
            else None,
            target=None if math.isinf(self.target[i]) else float(self.target[i]),
            wheels=(float(self.wheels[i, 0]), float(self.wheels[i, 1]))
            if self.wheeled[i]
            else None,
        )


class RobotDraws:
    """Every robot's uniform [0, 1) draws, buffered as one ``(n, width)`` array.

    Robot i's numbers come from its own generator in the order ``rng.random()`` gives
    them, exactly those of :class:`~epuck_swarm.seeding.UniformDraws`: a block size never
    changes the numbers, only how far ahead they are drawn. A compiled decision takes
    ``buffer[i, pos[i]]`` and advances ``pos[i]``; :meth:`ensure` tops up, before each
    decision, every row with fewer than it may need.
    """

    BLOCK = 64

    def __init__(self, rngs: Sequence[np.random.Generator], width: int = BLOCK):
        self.rngs = list(rngs)
        n = len(self.rngs)
        self.buffer = np.zeros((n, width))
        self.pos = np.full(n, width, dtype=np.int64)  # all used up: drawn on first need

    def ensure(self, need: int | np.ndarray) -> None:
        """Make at least ``need`` (per robot or for all) unused draws available in each row."""
        width = self.buffer.shape[1]
        left = width - self.pos
        short = np.flatnonzero(left < need)
        if not short.size:
            return
        most = int(np.max(need)) if np.ndim(need) else int(need)
        if most > width:
            grown = max(most, 2 * width)
            buf = np.zeros((self.buffer.shape[0], grown))
            buf[:, grown - width :] = self.buffer  # unused draws stay at the row's end
            self.buffer = buf
            self.pos += grown - width
        for i in short.tolist():
            self._refill(i)

    def _refill(self, i: int) -> None:
        """Row i's unused draws to its front, then fresh ones from its generator."""
        width = self.buffer.shape[1]
        p = int(self.pos[i])
        keep = width - p
        row = self.buffer[i]
        row[:keep] = row[p:].copy()
        row[keep:] = self.rngs[i].random(width - keep)
        self.pos[i] = 0

    def take(self, i: int) -> float:
        """Robot i's next draw, from Python (a program's set-up, a test)."""
        if self.pos[i] >= self.buffer.shape[1]:
            self._refill(i)
        v = float(self.buffer[i, self.pos[i]])
        self.pos[i] += 1
        return v


class SwarmProgram(abc.ABC):
    """The base of a built-in algorithm's swarm program (see the module docstring).

    Args:
        item_types: each robot's initial item type.
        rngs: one generator per robot (its only source of draws).
    """

    STATES: ClassVar[tuple[str, ...]] = ()
    ROLES: ClassVar[tuple[str, ...]] = ()
    #: The width of a broadcast's payload row (0: the robots never broadcast).
    PAYLOAD_WIDTH: ClassVar[int] = 0
    #: The most draws one robot takes in a step, besides one per message heard.
    DRAWS_PER_STEP: ClassVar[int] = 0
    #: What a checkpoint saves of a program (``epuck_swarm.state``): its columns and every
    #: robot's draws (its generator, its buffer of draws and how far it has used them).
    CHECKPOINT_STATE: ClassVar[tuple[Field, ...]] = (
        *columns("int64", "state", "role", "item_type"),
        *columns("bool", "destroyed"),
        Field("draw_rngs", GENERATOR, (N_ROBOTS,), attr="draws.rngs"),
        Field("draw_buffer", "float64", (N_ROBOTS, "draw_width"), attr="draws.buffer"),
        Field("draw_pos", "int64", (N_ROBOTS,), attr="draws.pos"),
    )

    def __init__(self, item_types: Sequence[Kind], rngs: Sequence[np.random.Generator]):
        n = len(item_types)
        self.n = n
        self.item_type = np.array([int(k) for k in item_types], dtype=np.int64)
        self.state = np.zeros(n, dtype=np.int64)
        self.role = np.zeros(n, dtype=np.int64)
        self.destroyed = np.zeros(n, dtype=np.bool_)
        self.draws = RobotDraws(rngs)

    # --- what observers read ------------------------------------------------------------

    def state_names(self) -> tuple[str, ...]:
        """Names of the state codes; the last is :data:`DESTROYED`."""
        return (*self.STATES, DESTROYED)

    def role_names(self) -> tuple[str, ...]:
        """Names of the role codes; the last is :data:`DESTROYED`."""
        return (*self.ROLES, DESTROYED)

    def columns(self) -> SwarmColumns:
        """The state, role and item-type columns, destroyed robots as ``destroyed``."""
        d = self.destroyed
        if d.any():
            return SwarmColumns(
                np.where(d, len(self.STATES), self.state),
                self.state_names(),
                np.where(d, len(self.ROLES), self.role),
                self.role_names(),
                np.where(d, 0, self.item_type),
                d,
            )
        return SwarmColumns(
            self.state, self.state_names(), self.role, self.role_names(), self.item_type, d
        )

    # --- what the trial calls -----------------------------------------------------------

    def ensure_draws(self, senses: Senses) -> None:
        """Top up every robot's draws for this step: the program's most, plus its messages."""
        need = self.DRAWS_PER_STEP
        if self.PAYLOAD_WIDTH and senses.msg_start[-1]:
            self.draws.ensure(need + np.diff(senses.msg_start))
        elif need:
            self.draws.ensure(need)

    @abc.abstractmethod
    def decide(self, senses: Senses) -> Commands:
        """This step's commands for every robot (destroyed ones stop)."""

    def disable(self, ids: Sequence[int]) -> None:
        """Robots destroyed: they report ``destroyed`` and never act again."""
        self.destroyed[list(ids)] = True

    def measures(self) -> dict[str, Any]:
        """The run totals the algorithm declares (none by default)."""
        return {}

    def payload(self, row: np.ndarray) -> Any:
        """A broadcast payload row as the per-robot controller's payload object."""
        return tuple(row.tolist())

    def payload_row(self, payload: Any) -> Sequence[float]:
        """The per-robot controller's payload object as a row of floats."""
        return [float(v) for v in payload]

    def robots(self) -> list[RobotView]:
        """A read-only view per robot (``state``, ``role``, ``item_type``), for observers."""
        return [RobotView(self, i) for i in range(self.n)]


@dataclass(frozen=True)
class SwarmColumns:
    """The swarm's state as observers read it: codes into names, and item types.

    Attributes:
        state: ``(n,)`` codes into ``state_names``; ``role`` likewise into ``role_names``.
        item_type: ``(n,)`` Kind values (NOTHING for a destroyed robot).
        destroyed: ``(n,)`` bool.
    """

    state: np.ndarray
    state_names: tuple[str, ...]
    role: np.ndarray
    role_names: tuple[str, ...]
    item_type: np.ndarray
    destroyed: np.ndarray

    @classmethod
    def of(cls, controllers: Sequence[Any]) -> SwarmColumns:
        """The columns of per-robot controllers (names coded in order of appearance)."""
        states = [c.state for c in controllers]
        roles = [c.role for c in controllers]
        s_codes, s_names = _codes(states)
        r_codes, r_names = _codes(roles)
        item = np.array([int(c.item_type) for c in controllers], dtype=np.int64)
        destroyed = np.array([s == DESTROYED for s in states], dtype=np.bool_)
        return cls(s_codes, s_names, r_codes, r_names, item, destroyed)

    def state_list(self) -> list[str]:
        """Every robot's state name."""
        names = self.state_names
        return [names[c] for c in self.state.tolist()]

    def role_list(self) -> list[str]:
        """Every robot's role name."""
        names = self.role_names
        return [names[c] for c in self.role.tolist()]

    def counts(self, which: str) -> dict[str, int]:
        """``{name: robots}`` for ``state`` or ``role``, names in order of first appearance.

        The order is that of ``collections.Counter`` over the robots, which the recorder's
        new columns follow.
        """
        codes = self.state if which == "state" else self.role
        names = self.state_names if which == "state" else self.role_names
        if not codes.size:
            return {}
        uniq, first, count = np.unique(codes, return_index=True, return_counts=True)
        order = np.argsort(first, kind="stable")
        return {names[int(uniq[k])]: int(count[k]) for k in order.tolist()}

    def code_of(self, which: str, name: str) -> int:
        """The code of a state or role name (-1 when no robot can have it)."""
        names = self.state_names if which == "state" else self.role_names
        return names.index(name) if name in names else -1


def _codes(names: list[str]) -> tuple[np.ndarray, tuple[str, ...]]:
    index: dict[str, int] = {}
    codes = [index.setdefault(s, len(index)) for s in names]
    return np.array(codes, dtype=np.int64), tuple(index)


class RobotView:
    """One robot of a swarm program, read as a controller (state, role, item type).

    For observers written against controllers (a viewer, a snapshot, the checks); it
    cannot ``act``: the program decides. A destroyed robot's view is wrapped in
    :class:`~epuck_swarm.faults.Destroyed` by ``Trial.disable``, as a controller is, and
    reads what the robot was.
    """

    __slots__ = ("_program", "_i")

    def __init__(self, program: SwarmProgram, i: int):
        self._program = program
        self._i = i

    @property
    def declares(self) -> type:
        """The program's class, which declares the states (``STATES``) and roles."""
        return type(self._program)

    @property
    def state(self) -> str:
        """The robot's state name."""
        p = self._program
        return p.STATES[int(p.state[self._i])]

    @property
    def role(self) -> str:
        """The robot's role name."""
        p = self._program
        return p.ROLES[int(p.role[self._i])]

    @property
    def item_type(self) -> Kind:
        """The item type it forages now."""
        return Kind(int(self._program.item_type[self._i]))

    def act(self, perception: Perception) -> Action:
        """A view does not decide (the program does); a destroyed robot's STOP."""
        return STOP


def columns_of(trial: Any) -> SwarmColumns:
    """A trial's state columns (``Trial.columns``; built from its controllers otherwise)."""
    columns = getattr(trial, "columns", None)
    return columns() if columns is not None else SwarmColumns.of(trial.controllers)


def commands_of(trial: Any) -> Commands:
    """A trial's last actions as columns (``Trial.step_commands``; from ``actions`` else)."""
    commands = getattr(trial, "step_commands", None)
    return commands() if commands is not None else Commands.of(getattr(trial, "actions", ()), None)
