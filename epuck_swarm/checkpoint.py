"""Checkpoints: a running trial as declared arrays, written atomically and rebuilt bit for bit.

A checkpoint is a zip archive that numpy opens as an ``.npz``: ``header.json``, then one
``.npy`` member per saved value, ``<part>/<field>.npy``. The parts are the trial's clock,
the backend, the broadcasts in flight, the swarm program (the swarm path) or the per-robot
controllers, the recorder, its motion meter and the fault injector; each declares what it
saves (``CHECKPOINT_STATE``, :mod:`epuck_swarm.state`), and the header holds every part's
class and declaration beside the format number, the run's configuration and seed, its swarm
size and world side, the step and the cadence; a SHA-256 covers all of it. What a checkpoint
may hold is the declaration of the built-in parts, held by ``tests/test_checkpoint_schema.py``
to ``tests/data/checkpoint_schema.json`` and :data:`FORMAT` (:mod:`.checkpoint_schema`).

Loading runs no code from the file: it imports nothing the file names (a class name is only
compared with the trial rebuilt from the configuration), and reads every array with
``allow_pickle=False``. Checkpoints travel between people and clusters, so no pickle.

To resume is to build the trial afresh from its configuration and seed, then lay the saved
values over its parts (:func:`restore`). A trial that writes checkpoints continues, after
each one, on the trial rebuilt from it, exactly as a resumed trial does, so that the two are
the same run: Chipmunk's contact cache (its warm-started impulses) cannot be saved and is
rebuilt empty on both paths.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import io
import json
import re
import struct
import zipfile
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import __version__, files, state
from .backends.mechanics import NO_BROADCASTS, Broadcasts
from .errors import ConfigError
from .state import N_ROBOTS, SIZE, Field

#: Bumped whenever what a checkpoint holds or how it is laid out changes: 3, the cadence;
#: 4, state by declaration (``tests/data/checkpoint_schema.json`` holds what it declares).
FORMAT = 4
KIND = "epuck-swarm checkpoint"
#: How every zip archive (a checkpoint is one) begins: a local file header.
_ZIP_MAGIC = b"PK\x03\x04"
_HEADER = "header.json"
_EPOCH = (1980, 1, 1, 0, 0, 0)
#: The parts of a trial a checkpoint holds, in the order they are written and restored.
PARTS = ("backend", "broadcasts", "swarm", "controllers", "trial", "recorder", "motion", "faults")


@dataclass(frozen=True)
class Checkpoint:
    """A loaded checkpoint, not yet rebuilt into a trial.

    Attributes:
        header: format, package version, ``spec`` (the RunSpec's fields), ``seed``,
            ``robots``, ``size``, ``t``, ``every`` (the cadence), ``path`` (``swarm`` or
            ``per_robot``) and ``parts`` (each part's class and fields).
        parts: ``{part: {field: {"": values, "#lengths": ...}}}`` (empty from :func:`peek`).
        path: where it was read from.
    """

    header: dict[str, Any]
    parts: dict[str, dict[str, dict[str, np.ndarray]]]
    path: Path

    @property
    def t(self) -> int:
        """The steps done when it was taken."""
        return int(self.header["t"])

    @property
    def every(self) -> int:
        """The cadence its run wrote checkpoints at (steps; 0: it was written alone).

        A run resumed from it writes on at this cadence, rebuilding at the same steps as the
        run it came from, so that it is that run.
        """
        return int(self.header.get("every", 0))

    def spec(self) -> Any:
        """The RunSpec of the run it was taken from (a ConfigError if it holds none)."""
        from .runspec import RunSpec

        try:
            return RunSpec(**self.header["spec"])
        except (TypeError, KeyError) as e:
            raise ConfigError(
                "--resume", str(self.path), f"a checkpoint with a run spec ({e})"
            ) from None


def spec_fields(spec: Any) -> dict[str, Any]:
    """A RunSpec's own fields as plain data (what RunSpec(**fields) rebuilds)."""
    return {f.name: getattr(spec, f.name) for f in dataclasses.fields(spec)}


# ------------------------------------------------------------------ a trial's parts
def saved(observer: Any) -> bool:
    """Whether a checkpoint holds this observer (the recorder and the fault injector)."""
    from .faults import FaultInjector
    from .recorder import Recorder

    return isinstance(observer, Recorder | FaultInjector)


def controller_fields(cls: type) -> tuple[Field, ...]:
    """What a per-robot controller class saves of one robot (its ``CHECKPOINT_STATE``).

    Raises:
        ConfigError: the class declares nothing, or declares None (it cannot be saved).
    """
    if not hasattr(cls, "CHECKPOINT_STATE"):
        raise ConfigError(
            "--checkpoint-every",
            state.qualname(cls),
            "a controller class that declares CHECKPOINT_STATE, the fields a checkpoint "
            "saves of each robot (docs/checkpoints.md, 'Your controller's state'; () if it "
            "keeps no state between steps)",
        )
    if cls.CHECKPOINT_STATE is None:
        raise ConfigError(
            "--checkpoint-every",
            state.qualname(cls),
            "a controller that can be checkpointed (it declares CHECKPOINT_STATE = None)",
        )
    return tuple(Field(*f) if isinstance(f, tuple) else f for f in cls.CHECKPOINT_STATE)


def _robots(trial: Any) -> state.Swarm:
    """The per-robot controllers as one part (a destroyed robot's as it was)."""
    from .faults import Destroyed

    if not trial.plan.controller.checkpoints:
        raise ConfigError(
            "--checkpoint-every",
            trial.plan.algorithm,
            "a controller that can be checkpointed (its ControllerSpec says checkpoints=False)",
        )

    robots = [c.was if isinstance(c, Destroyed) else c for c in trial.controllers]
    classes = {type(c) for c in robots}
    if len(classes) != 1:
        names = ", ".join(sorted(state.qualname(c) for c in classes))
        raise ConfigError("--checkpoint-every", names, "a swarm of one controller class")
    return state.Swarm(robots, controller_fields(classes.pop()))


def _message(trial: Any) -> state.MessageLayout:
    try:
        return state.message_layout(trial.plan.controller.message_type)
    except TypeError as e:
        raise ConfigError("--checkpoint-every", trial.plan.algorithm, f"an algorithm {e}") from None


class Outbox:
    """The broadcasts sent in the last step, to be heard in the next: a part of a checkpoint.

    A payload is saved as a row of floats: the swarm path's already is one; the per-robot
    path's message objects go through their type's layout (``state.MessageLayout``).
    """

    CHECKPOINT_STATE = (
        Field("senders", "int64", ("messages",)),
        Field("x", "float64", ("messages",)),
        Field("y", "float64", ("messages",)),
        Field("payloads", "float64", ("messages", "width")),
    )

    def __init__(self, trial: Any):
        self.trial = trial

    def checkpoint_state(self) -> dict[str, Any]:
        """The backend's outbox, payloads as rows."""
        sent = self.trial.backend.outbox
        payloads = sent.payloads
        if not len(payloads):
            payloads = np.zeros((0, 0))
        elif not isinstance(payloads, np.ndarray):
            layout = _message(self.trial)
            payloads = np.array([layout.row(p) for p in payloads], dtype=np.float64)
        return {"senders": sent.senders, "x": sent.x, "y": sent.y, "payloads": payloads}

    def restore_state(self, values: dict[str, Any]) -> None:
        """Set the backend's outbox (payloads as the trial's path holds them)."""
        rows: Any = values["payloads"]
        if not values["senders"].size:
            self.trial.backend.outbox = NO_BROADCASTS
            return
        if self.trial.program is None:
            rows = tuple(_message(self.trial).of(r) for r in rows.tolist())
        self.trial.backend.outbox = Broadcasts(values["senders"], values["x"], values["y"], rows)


def _observer(trial: Any, cls: type) -> Any:
    return next((o for o in trial.observers if isinstance(o, cls)), None)


def _parts(trial: Any, recorder: Any = None) -> Iterator[tuple[str, Any]]:
    """``(name, part)`` of every part of ``trial`` a checkpoint holds, in :data:`PARTS` order.

    ``recorder``: the recorder to save or restore (None: the trial's).
    """
    from .faults import FaultInjector
    from .recorder import Recorder

    yield "backend", trial.backend
    yield "broadcasts", Outbox(trial)
    if trial.program is not None:
        yield "swarm", trial.program
    else:
        yield "controllers", _robots(trial)
    yield "trial", trial
    recorder = recorder if recorder is not None else _observer(trial, Recorder)
    if recorder is None:
        raise ConfigError("--checkpoint-every", "a trial without a recorder", "Trial.run's")
    yield "recorder", recorder
    yield "motion", recorder.motion
    injector = _observer(trial, FaultInjector)
    if injector is not None:
        yield "faults", injector


def check_saveable(trial: Any) -> None:
    """Fail now, with a one-line ConfigError, if ``trial`` cannot be checkpointed.

    ``Trial.run`` calls it before the first step of a run that writes checkpoints: a
    controller without a declaration fails at once, not hours later.
    """
    for _ in _parts(trial):
        pass
    if trial.program is None and trial.plan.controller.message_type is not None:
        _message(trial)


# ------------------------------------------------------------------------- writing
def _digest(header: dict[str, Any], members: Sequence[bytes]) -> str:
    """SHA-256 of the header (but its own checksum) and every member, in order."""
    head = json.dumps({k: v for k, v in header.items() if k != "sha256"}, sort_keys=True)
    h = hashlib.sha256(head.encode())
    for data in members:
        h.update(b"\0")
        h.update(data)
    return h.hexdigest()


def _member(part: str, field: str, suffix: str) -> str:
    return f"{part}/{field}{suffix}.npy"


#: An .npy record's header as numpy writes it (format 1.0) and as :func:`_array` reads it.
_NPY_MAGIC = b"\x93NUMPY\x01\x00"
_NPY_HEADER = re.compile(
    r"\{'descr': '([<>|](?:b1|i1|i2|i4|i8|u1|u8|f8|U\d{1,6}))', 'fortran_order': False, "
    r"'shape': \(((?:\d+, )*\d*,?)\), \} *\n"
)


def _npy(a: np.ndarray) -> bytes:
    """``a`` as an ``.npy`` record (numpy's format 1.0, what ``np.load`` reads)."""
    shape = f"({a.shape[0]},)" if a.ndim == 1 else f"({', '.join(map(str, a.shape))})"
    text = f"{{'descr': '{a.dtype.str}', 'fortran_order': False, 'shape': {shape}, }}"
    pad = -(len(_NPY_MAGIC) + 2 + len(text) + 1) % 64
    head = (text + " " * pad + "\n").encode("latin1")
    return _NPY_MAGIC + struct.pack("<H", len(head)) + head + np.ascontiguousarray(a).tobytes()


def _array(blob: bytes) -> np.ndarray:
    """An ``.npy`` record of :func:`_npy` (a ValueError for anything else: no pickled objects).

    The header is matched, not evaluated (numpy's reader runs ``ast.literal_eval`` on it, a
    tenth of a millisecond an array), and only the dtypes a field may have are accepted.
    """
    if not blob.startswith(_NPY_MAGIC) or len(blob) < 10:
        raise ValueError("holds an array that is not an .npy record")
    (length,) = struct.unpack("<H", blob[8:10])
    match = _NPY_HEADER.fullmatch(blob[10 : 10 + length].decode("latin1"))
    if match is None:
        raise ValueError("holds an array of a dtype or layout no field has")
    dtype = np.dtype(match.group(1))
    shape = tuple(int(n) for n in match.group(2).split(",") if n.strip())
    count = int(np.prod(shape)) if shape else 1
    if len(blob) - 10 - length != count * dtype.itemsize:
        raise ValueError("holds an array whose size is not its shape's")
    return np.frombuffer(blob, dtype, count, 10 + length).reshape(shape)


def capture(trial: Any, every: int = 0) -> bytes:
    """The zipped bytes of ``trial``'s checkpoint now.

    ``every`` is the cadence its run writes checkpoints at (0: none): a continuous run
    rebuilds its space at each checkpoint, so a resumed run must rebuild at the same steps
    to be the same run (:attr:`Checkpoint.every`).

    Raises:
        ConfigError: a part that cannot be saved (:func:`check_saveable`).
        TypeError: a part whose values do not match its declaration (a bug in that part).
    """
    lengths = {N_ROBOTS: trial.backend.n_robots, SIZE: int(trial.world.size)}
    members: list[tuple[str, bytes]] = []
    described: dict[str, Any] = {}
    for name, part in _parts(trial):
        fields = state.fields_of(part)
        arrays = state.save(part)
        try:
            state.check(fields, arrays, lengths, name)
        except ValueError as e:
            raise TypeError(f"{state.class_of(part)} {e}") from None
        described[name] = {"class": state.class_of(part), "fields": [f.describe() for f in fields]}
        for f in fields:
            for suffix in state.suffixes(f):
                members.append((_member(name, f.name, suffix), _npy(arrays[f.name][suffix])))
    header = {
        "kind": KIND,
        "format": FORMAT,
        "version": __version__,
        "spec": spec_fields(trial.spec),
        "seed": trial.seed,
        "robots": lengths[N_ROBOTS],
        "size": lengths[SIZE],
        "t": trial.t,
        "every": int(every),
        "path": "swarm" if trial.program is not None else "per_robot",
        "parts": described,
    }
    header["sha256"] = _digest(header, [data for _, data in members])
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as z:  # stored: deflate cost a third of a write
        # A fixed date: the same state always gives the same bytes.
        z.writestr(zipfile.ZipInfo(_HEADER, _EPOCH), json.dumps(header))
        for name, data in members:
            z.writestr(zipfile.ZipInfo(name, _EPOCH), data, zipfile.ZIP_STORED)
    return out.getvalue()


def save(trial: Any, directory: str | Path, keep: int = 2, every: int = 0) -> tuple[Path, bytes]:
    """Write ``directory/step_<t>.ckpt`` atomically and keep the newest ``keep`` of them.

    ``every``: the run's cadence, recorded in the header (:func:`capture`). Returns the path
    and the bytes written (:func:`parse` reads them back).
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    data = capture(trial, every)
    path = files.write_bytes(directory / f"step_{trial.t}.ckpt", data)
    for old in _by_step(directory)[:-keep]:
        old.unlink(missing_ok=True)
    return path, data


def _step_of(path: Path) -> int:
    try:
        return int(path.stem.removeprefix("step_"))
    except ValueError:
        return -1


def _by_step(directory: str | Path) -> list[Path]:
    """The ``step_<t>.ckpt`` files of ``directory``, oldest first."""
    return sorted(Path(directory).glob("step_*.ckpt"), key=_step_of)


def latest(directory: str | Path) -> Path | None:
    """The newest ``step_<t>.ckpt`` in ``directory``, or None."""
    found = _by_step(directory)
    return found[-1] if found else None


# ------------------------------------------------------------------------- reading
def load(path: str | Path, field: str = "--resume") -> Checkpoint:
    """Read and check a checkpoint; every problem is a one-line ConfigError naming ``field``."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(field, str(path), "an existing checkpoint file (step_<t>.ckpt)")
    return parse(path.read_bytes(), path, field)


def peek(path: str | Path, field: str = "--resume") -> Checkpoint:
    """A checkpoint checked whole but read only as far as its header (``parts`` empty).

    What a design asks of its ``from`` checkpoints each time it lists its configurations:
    kept per file and modification time, so the arrays are not decoded again and again.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(field, str(path), "an existing checkpoint file (step_<t>.ckpt)")
    return _header(str(path), path.stat().st_mtime_ns, field)


@functools.lru_cache(maxsize=256)
def _header(path: str, mtime_ns: int, field: str) -> Checkpoint:
    return parse(Path(path).read_bytes(), Path(path), field, whole=False)


def _declared(header: dict[str, Any]) -> dict[str, tuple[Field, ...]]:
    """Each part's fields as the header declares them (a ValueError if malformed)."""
    parts = header.get("parts")
    if not isinstance(parts, dict) or not set(parts) <= set(PARTS):
        raise ValueError("has no list of parts")
    out = {}
    for name, part in parts.items():
        try:
            out[name] = tuple(
                Field(f["name"], f["dtype"], tuple(f["shape"])) for f in part["fields"]
            )
        except (TypeError, KeyError) as e:
            raise ValueError(f"declares its part {name} malformed ({e})") from None
    return out


def _arrays_of(declared: dict[str, tuple[Field, ...]]) -> list[tuple[str, str, str]]:
    """``(part, field, suffix)`` of every array the declaration holds, in the file's order."""
    return [
        (part, f.name, suffix)
        for part, fields in declared.items()
        for f in fields
        for suffix in state.suffixes(f)
    ]


def members_of(header: dict[str, Any]) -> list[str]:
    """The array members a header declares, in the order the checksum covers them."""
    return [_member(*w) for w in _arrays_of(_declared(header))]


def parse(data: bytes, path: Path, field: str = "--resume", whole: bool = True) -> Checkpoint:
    """A checkpoint from its bytes; every problem is a one-line ConfigError naming ``field``.

    ``whole=False`` checks everything but decodes only the header.
    """

    def bad(why: str) -> ConfigError:
        return ConfigError(field, str(path), f"an epuck-swarm checkpoint; this one {why}")

    if not data.startswith(_ZIP_MAGIC):
        raise bad(
            "is not a checkpoint at all (not a zip archive; checkpoints are the "
            "step_<t>.ckpt files that --checkpoint-every writes)"
        )
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as z:
            names = set(z.namelist())
            if _HEADER not in names:
                raise bad("is a zip without a checkpoint's members")
            header = json.loads(z.read(_HEADER))
            if not isinstance(header, dict) or header.get("kind") != KIND:
                raise bad("is not one (no epuck-swarm header)")
            if header.get("format") != FORMAT:
                raise bad(
                    f"was written in checkpoint format {header.get('format')} (by epuck-swarm "
                    f"{header.get('version')}); this version ({__version__}) reads format "
                    f"{FORMAT} only: resume it with the version that wrote it"
                )
            declared = _declared(header)
            wanted = _arrays_of(declared)
            if not {_member(*w) for w in wanted} <= names:
                raise bad("lacks arrays its header declares")
            raw = [z.read(_member(*w)) for w in wanted]
    except ConfigError:
        raise
    except ValueError as e:
        raise bad(str(e)) from None
    except Exception as e:  # noqa: BLE001  (zip, zlib, struct and JSON errors alike)
        raise bad(f"cannot be read ({type(e).__name__}: truncated or corrupt)") from None
    if _digest(header, raw) != header.get("sha256"):
        raise bad("does not match its checksum (corrupt)")
    every = header.get("every")
    if isinstance(every, bool) or not isinstance(every, int) or every < 0:
        raise bad(f"records the cadence {every!r}, not a whole number of steps")
    if not whole:
        return Checkpoint(header, {}, path)
    parts: dict[str, dict[str, dict[str, np.ndarray]]] = {n: {} for n in declared}
    try:
        for (part, name, suffix), blob in zip(wanted, raw, strict=True):
            a = _array(blob)
            parts[part].setdefault(name, {})[suffix] = a
        lengths = {N_ROBOTS: int(header["robots"]), SIZE: int(header["size"])}
        for part, fields in declared.items():
            state.check(fields, parts[part], lengths, part)
    except (ValueError, TypeError, KeyError) as e:
        raise bad(str(e) if isinstance(e, ValueError) else f"cannot be read ({e!r})") from None
    return Checkpoint(header, parts, path)


# ----------------------------------------------------------------------- restoring
def restore(ck: Checkpoint, observers: Any = (), spec: Any = None) -> Any:
    """The trial of ``ck``, rebuilt from its configuration and laid over with its state.

    Args:
        ck: a loaded checkpoint.
        observers: observers to attach that are not in the checkpoint (a viewer, painters).
        spec: the run spec to go on with: a branch's (``branch.branch_spec``); None: the
            checkpoint's own.
    """
    from .plan import resolve

    plan = resolve(
        spec if spec is not None else ck.spec(),
        int(ck.header["seed"]),
        n_robots=int(ck.header["robots"]),
    )
    return rebuild(plan, ck, observers)


def continued(trial: Any, ck: Checkpoint) -> Any:
    """The trial a running ``trial`` goes on as after writing ``ck``: rebuilt from it.

    Its plan (world, swarm) is the running trial's; the observers a checkpoint does not
    hold (a viewer, painters) carry on.
    """
    return rebuild(trial.plan, ck, [o for o in trial.observers if not saved(o)])


def rebuild(plan: Any, ck: Checkpoint, observers: Any = ()) -> Any:
    """A fresh trial of ``plan`` with ``ck``'s state laid over it.

    The trial takes the path the checkpoint was written on (its swarm program or its
    per-robot controllers). The saved recorder and fault injector are laid over a fresh
    recorder and the trial's own injector and listed in ``trial.restored``; a fresh
    injector the checkpoint lacks (a branch that adds faults) stays, to be started by
    ``Trial.run``, and one the plan lacks (a branch without faults) is left out; then
    ``observers``.
    """
    from .faults import FaultInjector
    from .recorder import Recorder
    from .trial import Trial

    trial = Trial.build(plan, observers=[], per_robot=ck.header.get("path") == "per_robot")
    recorder = Recorder(plan.record_every)
    try:
        if ck.header["robots"] != plan.n_robots or ck.header["size"] != plan.world.size:
            raise ValueError("holds another swarm or world than its configuration's")
        live = dict(_parts(trial, recorder))
        if set(ck.parts) - {"faults"} != set(live) - {"faults"}:
            raise ValueError(f"holds the parts {sorted(ck.parts)}, the trial {sorted(live)}")
        for name, part in live.items():
            if name in ck.parts:
                _restore_part(name, part, ck.parts[name], ck.header["parts"][name])
    except (ValueError, TypeError, KeyError, IndexError) as e:
        raise ConfigError(
            "--resume", str(ck.path), f"an epuck-swarm checkpoint; this one {e}"
        ) from None
    recorder.resume(trial)
    injector = _observer(trial, FaultInjector)
    restored = [recorder, *([injector] if injector is not None and "faults" in ck.parts else [])]
    fresh = [injector] if injector is not None and injector not in restored else []
    trial.observers = [*restored, *fresh, *observers]
    trial.restored = restored
    return trial


def _restore_part(
    name: str, part: Any, arrays: dict[str, dict[str, np.ndarray]], described: dict[str, Any]
) -> None:
    """Lay one part's saved arrays over the fresh part, if both declare the same."""
    if described.get("class") != state.class_of(part):
        raise ValueError(
            f"holds its {name} as a {described.get('class')}, where the trial has a "
            f"{state.class_of(part)}"
        )
    if described.get("fields") != [f.describe() for f in state.fields_of(part)]:
        raise ValueError(f"declares its {name} otherwise than this version does")
    state.restore(part, arrays)
