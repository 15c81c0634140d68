"""The controller checks: a registered controller keeps to what its ``ControllerSpec`` declares.

Each check runs a small real trial (or builds run specs) and raises a
:class:`~.scenes.ConformanceError` naming the check, the controller and the backend.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from .. import registry, validation
from ..contract import Action, Kind
from ..errors import ConfigError
from ..registry import ControllerSpec
from ..runspec import RunSpec
from ..seeding import robot_streams
from ..trial import Trial
from ..validation import Declared, OneOf, Range, Rule
from .scenes import ConformanceError

#: The small trial every check runs: a 12 x 12 world, 40 steps.
SMALL: dict[str, Any] = dict(
    size=12, density=0.3, ratio=0.5, swarm_density=0.7, steps=40, record_every=20
)


class ControllerCheck(NamedTuple):
    """A named controller check: ``run(spec, backend)`` and the declaration it holds."""

    run: Callable[[ControllerSpec, str], None]
    contract: str
    per_backend: bool


def _fail(check: str, spec: ControllerSpec, backend: str, detail: str) -> ConformanceError:
    where = f"{spec.name} on {backend}" if CHECKS[check].per_backend else spec.name
    return ConformanceError(check, where, detail, CHECKS[check].contract)


def check_acts(
    spec: ControllerSpec, backend: str, steps: int = SMALL["steps"], per_robot: bool = False
) -> None:
    """``act`` returns an Action; broadcasts, states and roles are the declared ones.

    A controller with a swarm program is checked on both paths: its program's commands
    (each broadcast row read back as its payload) and its per-robot controllers' Actions.
    """
    if spec.program is not None and not per_robot:
        check_acts(spec, backend, steps, per_robot=True)
    trial = Trial.build(
        RunSpec(algorithm=spec.name, backend=backend, **SMALL), 1, per_robot=per_robot
    )
    states: set[str] = set()
    roles: set[str] = set()
    for t in range(steps):
        trial.step()
        actions: Any = trial.actions
        if trial.program is not None:
            cmd, program = trial.step_commands(), trial.program
            actions = [cmd.action(i, program.payload) for i in range(len(cmd))]
        for i, a in enumerate(actions):
            if not isinstance(a, Action):
                raise _fail("acts", spec, backend, f"robot {i} returned {a!r} in step {t}")
            if a.broadcast is None:
                continue
            if spec.message_type is None or not isinstance(a.broadcast, spec.message_type):
                raise _fail(
                    "acts",
                    spec,
                    backend,
                    f"robot {i} broadcast {a.broadcast!r} in step {t}; message_type is "
                    f"{getattr(spec.message_type, '__name__', None)}",
                )
        states.update(c.state for c in trial.controllers)
        roles.update(c.role for c in trial.controllers)
    for what, seen, declared in (
        ("states", states, spec.states),
        ("roles", roles, spec.roles),
        ("waiting states", set(spec.waiting), spec.states),
        ("fault targets", set(spec.faults.targets), spec.roles),
    ):
        extra = sorted(seen - set(declared))
        if extra:
            raise _fail("acts", spec, backend, f"{what} {extra} are not declared")


#: Values of another kind than a field's, for each kind (numeric strings are not here:
#: ``--param`` text is parsed at the command line, so a string is never a number).
WRONG_KIND: dict[type, tuple[Any, ...]] = {
    bool: ("maybe", 2, 1.5),
    int: (1.5, "many", True, math.nan),
    float: (math.nan, math.inf, "much", True),
    str: (1, True),
}


def _below(low: float, kind: type, open_: bool) -> list[float]:
    if kind is int:
        return [math.floor(low) if open_ else math.ceil(low) - 1]
    near = low if open_ else math.nextafter(low, -math.inf)
    return [near, low - max(1.0, abs(low))]


def _above(high: float, kind: type, open_: bool) -> list[float]:
    if kind is int:
        return [math.ceil(high) if open_ else math.floor(high) + 1]
    near = high if open_ else math.nextafter(high, math.inf)
    return [near, high + max(1.0, abs(high))]


def _outside(rule: Rule, kind: type) -> list[Any]:
    """Values of the field's kind that ``rule`` refuses."""
    if isinstance(rule, OneOf):
        allowed = set(rule.choices) | set(rule.full() if rule.full is not None else ())
        return [] if kind is not str else [c for c in ("no such choice",) if c not in allowed]
    if kind not in (int, float):
        return []
    out: list[Any] = []
    if rule.low is not None:
        out += _below(rule.low, kind, rule.low_open)
    if rule.high is not None:
        out += _above(rule.high + rule.slack, kind, rule.high_open)
    if rule.odd and kind is int:
        start = math.ceil(rule.low) if rule.low is not None else 0
        even = [v for v in (start, start + 1, start + 2) if v % 2 == 0]
        out += [
            v for v in even if Range(rule.low, rule.high, rule.low_open, rule.high_open).holds(v)
        ][:1]
    return out


def bad_values(field: Declared) -> list[Any]:
    """The values a field's declaration refuses, derived from that declaration alone.

    Values of its kind just outside each declared range (and far outside it), an even
    number where only odd ones are allowed, a string not among its choices; then values of
    another kind, and None unless the hint allows it. A field without a declared rule
    gets the values of another kind only; one whose type is not checked (a tuple, a dict)
    none.
    """
    if field.kind is None:
        return []
    out: list[Any] = []
    for rule in field.rules:
        out += _outside(rule, field.kind)
    out += WRONG_KIND[field.kind]
    return out if field.optional else [*out, None]


def check_parameters(spec: ControllerSpec, backend: str = "") -> None:
    """Every parameter field refuses what its declaration refuses, naming the field.

    The bad values come from each field's own declaration (:func:`bad_values`): a
    controller is held to what it says it accepts, not to a guess.
    """
    backend = backend or (spec.backends[0] if spec.backends else RunSpec.backend)
    for name, field in validation.declared(spec.params_type).items():
        for bad in bad_values(field):
            label = f"{spec.name}.{name}"
            try:
                RunSpec(algorithm=spec.name, backend=backend, params={spec.name: {name: bad}})
            except ConfigError as e:
                if not re.search(rf"{re.escape(label)}\b", str(e)):
                    raise _fail(
                        "parameters", spec, backend, f"{label}={bad!r}: the error {e} names another"
                    ) from None
                continue
            allowed = field.describe()
            raise _fail(
                "parameters", spec, backend, f"{label}={bad!r} was accepted (declared: {allowed})"
            )


def _trace(spec: ControllerSpec, backend: str, seed: int, per_robot: bool = False) -> str:
    """A digest of a small run: poses, loads, states, roles, item types and actions."""
    trial = Trial.build(
        RunSpec(algorithm=spec.name, backend=backend, **SMALL), seed, per_robot=per_robot
    )
    h = hashlib.sha256()
    for _ in range(SMALL["steps"]):
        trial.step()
        h.update(trial.backend.poses().tobytes())
        h.update(trial.backend.carried().tobytes())
        cols = trial.columns()
        h.update(repr((cols.state_list(), cols.role_list(), cols.item_type.tolist())).encode())
        cmd = trial.step_commands()
        for column in (cmd.heading, cmd.speed, cmd.avoid, cmd.grip, cmd.release, cmd.target):
            h.update(np.asarray(column, dtype=np.float64).tobytes())
        h.update(np.where(cmd.wheeled[:, None], cmd.wheels, 0.0).tobytes())
        h.update(cmd.broadcast.tobytes())
    return h.hexdigest()


def check_deterministic(spec: ControllerSpec, backend: str) -> None:
    """Gymnasium's determinism check: the same seed gives the same run, bit for bit."""
    if _trace(spec, backend, 3) != _trace(spec, backend, 3):
        raise _fail("deterministic", spec, backend, "two runs of seed 3 differ")


def check_paths(spec: ControllerSpec, backend: str) -> None:
    """A swarm program gives the run its per-robot controllers give, bit for bit."""
    if spec.program is None:
        return
    if _trace(spec, backend, 3) != _trace(spec, backend, 3, per_robot=True):
        raise _fail("paths", spec, backend, "the swarm path and the per-robot path differ")


class _Poses:
    """An observer (not checkpointed) that keeps a digest of every robot's pose per step."""

    def __init__(self) -> None:
        self.by_step: dict[int, str] = {}

    def start(self, trial: Trial) -> None:
        """Nothing before the first step."""

    def after_step(self, trial: Trial) -> None:
        """The step's digest."""
        self.by_step[trial.t] = hashlib.sha256(trial.backend.poses().tobytes()).hexdigest()

    def finish(self, trial: Trial) -> None:
        """Nothing after the last step."""


def check_checkpoint(spec: ControllerSpec, backend: str) -> None:
    """A run checkpointed half-way and resumed goes on as the run itself did, bit for bit.

    Every pose after the checkpoint, the series and the measures are compared, on each
    path the controller takes. A controller declaring ``CHECKPOINT_STATE = None`` (or a
    spec with ``checkpoints=False``) cannot be checkpointed and is not held to it.
    """
    from .. import checkpoint

    if not spec.checkpoints:
        return
    if spec.program is None:
        robot = spec.build_swarm(spec.params_type(), [Kind.P], robot_streams(0, 1))[0]
        if getattr(type(robot), "CHECKPOINT_STATE", ()) is None:
            return
    half = SMALL["steps"] // 2
    run = RunSpec(algorithm=spec.name, backend=backend, **SMALL)
    for per_robot in (False, True) if spec.program is not None else (True,):
        path = "per-robot path" if per_robot else "swarm path"
        with tempfile.TemporaryDirectory() as directory:
            whole = _Poses()
            trial = Trial.build(run, 3, observers=[whole], per_robot=per_robot)
            try:
                done = trial.run(checkpoint_every=half, checkpoints=Path(directory))
            except ConfigError as e:
                raise _fail("checkpoint", spec, backend, f"{path}: {e}") from None
            after = _Poses()
            ck = checkpoint.load(Path(directory) / f"step_{half}.ckpt")
            resumed = checkpoint.restore(ck, observers=[after]).run()
        if any(after.by_step[t] != whole.by_step[t] for t in after.by_step):
            first = min(t for t in after.by_step if after.by_step[t] != whole.by_step[t])
            raise _fail("checkpoint", spec, backend, f"{path}: the poses differ from step {first}")
        if _json(resumed.series) != _json(done.series) or resumed.measures != done.measures:
            raise _fail("checkpoint", spec, backend, f"{path}: the series or measures differ")


def _json(value: Any) -> str:
    return json.dumps(value, sort_keys=True, default=repr)


def check_refused(check: str, spec: ControllerSpec, backend: str) -> None:
    """A backend the spec does not declare (``ControllerSpec.backends``) refuses its runs."""
    try:
        RunSpec(algorithm=spec.name, backend=backend, **SMALL)
    except ConfigError as e:
        if e.field == "--backend":
            return
        raise _fail(check, spec, backend, f"refused, but naming {e.field}, not --backend") from None
    raise _fail(check, spec, backend, f"runs on {backend}, which it does not declare")


#: Every controller check by name.
CHECKS: dict[str, ControllerCheck] = {
    "acts": ControllerCheck(
        check_acts,
        "ControllerSpec: act returns an Action, every broadcast is a message_type, every "
        "state and role reported is declared, waiting <= states, faults.targets <= roles",
        per_backend=True,
    ),
    "parameters": ControllerCheck(
        check_parameters,
        "ControllerSpec.params_type: every field refuses what its declaration refuses (another "
        "type, None unless optional, outside its declared range or choices) with a ConfigError "
        "naming <controller>.<field>",
        per_backend=False,
    ),
    "deterministic": ControllerCheck(
        check_deterministic,
        "the seed alone decides a run: the same seed gives the same run, bit for bit",
        per_backend=True,
    ),
    "checkpoint": ControllerCheck(
        check_checkpoint,
        "CHECKPOINT_STATE: a run checkpointed half-way and resumed goes on as the run did, "
        "bit for bit (every pose, the series, the measures), on each path it takes",
        per_backend=True,
    ),
    "paths": ControllerCheck(
        check_paths,
        "ControllerSpec.program: the swarm program's run is the per-robot controllers' run, "
        "bit for bit (poses, loads, states, roles, item types, actions)",
        per_backend=True,
    ),
}


@contextmanager
def registered(spec: ControllerSpec) -> Iterator[None]:
    """``spec`` registered under its name while the block runs (RunSpec finds it by name)."""
    with registry.registered(spec):
        yield
