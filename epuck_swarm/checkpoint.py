"""Checkpoints: a running trial as data, written atomically and rebuilt bit for bit.

A checkpoint is a zip of three members: ``header.json`` (the format, the package version,
the run's configuration and seed, the step), ``state.json`` (the trial's mutable state as a
tree of plain JSON values) and ``arrays.npy`` (the numpy arrays the tree refers to, one
``.npy`` record after another, read with ``allow_pickle=False``). Loading runs no code from
the file: the tree names types only from a fixed list (this package's, the controllers' and
a few built-ins), and our code rebuilds them; anything else is a one-line error.
Checkpoints travel between people and clusters, so no ``pickle``.

What is saved is what the trial's future depends on and cannot be rebuilt from its
configuration: every controller, every random generator's state, the backend's robots and
items, the recorder's series, the motion meter, the fault injector. What is rebuilt (tables,
caches, the physics engine's objects) is named by each class's ``CHECKPOINT_DERIVED``; a
class with a ``checkpoint_state()`` (the continuous backend's pymunk space) saves that part
itself, and its ``restore_state(saved)`` (called with None when nothing was saved)
rebuilds what derives from the restored attributes.

To resume is to build the trial afresh from its configuration and seed, then lay the saved
state over it (:func:`restore`). A trial that writes checkpoints continues, after each one,
on the trial rebuilt from it, exactly as a resumed trial does, so that the two are the same
run: this is what makes the continuous backend restartable, since Chipmunk's contact cache
(its warm-started impulses) cannot be saved and is rebuilt empty on both paths.
"""

from __future__ import annotations

import collections
import contextlib
import contextvars
import dataclasses
import enum
import functools
import hashlib
import importlib
import io
import json
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import __version__, files
from .errors import ConfigError

#: Bumped whenever what a checkpoint holds or how it is laid out changes (3: the cadence).
FORMAT = 3
KIND = "epuck-swarm checkpoint"
#: The modules whose types a checkpoint may name.
TRUSTED = ("epuck_swarm.",)
#: The modules whose functions a checkpoint may name (a controller's state handlers).
HANDLERS = ("epuck_swarm.controllers.",)
_BUILTIN_FACTORIES = {"float": float, "int": int, "list": list}
_BIT_GENERATORS = ("PCG64", "PCG64DXSM", "Philox", "SFC64", "MT19937")
_MEMBERS = ("header.json", "state.json", "arrays.npy")
_EPOCH = (1980, 1, 1, 0, 0, 0)
#: How every zip archive (a checkpoint is one) begins: a local file header.
_ZIP_MAGIC = b"PK\x03\x04"


def _digest(header: dict[str, Any], body: bytes, arrays: bytes) -> str:
    """SHA-256 of the header (but its own checksum), the state and the arrays."""
    head = json.dumps({k: v for k, v in header.items() if k != "sha256"}, sort_keys=True)
    return hashlib.sha256(head.encode() + b"\0" + body + b"\0" + arrays).hexdigest()


def _name(cls: type) -> str:
    return f"{cls.__module__}:{cls.__qualname__}"


#: The modules of the run's own controller while a checkpoint is written or read, when it
#: is not this package's (a plugin's, a file's): :func:`controller_modules`.
_OWN: contextvars.ContextVar[tuple[str, ...]] = contextvars.ContextVar("own", default=())


def controller_modules(controller: Any) -> tuple[str, ...]:
    """The modules of a run's controller that are not this package's (a plugin's, a file's).

    The run loads that code anyway (by its entry point, or its file checked against the
    SHA-256 its configuration records), so its checkpoint may name the types and state
    handlers that code defines, and nothing else outside this package.
    """
    names = {
        getattr(controller.params_type, "__module__", ""),
        getattr(controller.build_swarm, "__module__", ""),
    }
    return tuple(sorted(n for n in names if n and not n.startswith(TRUSTED)))


@contextlib.contextmanager
def _owning(controller: Any):
    token = _OWN.set(controller_modules(controller))
    try:
        yield
    finally:
        _OWN.reset(token)


def _own(module: str) -> bool:
    return any(module == m or module.startswith(m + ".") for m in _OWN.get())


def _trusted(name: str) -> Any:
    """The class or function a checkpoint names, if it is one of ours; else a ValueError."""
    module, _, qual = name.partition(":")
    if not (module.startswith(TRUSTED) or _own(module)) or not qual:
        raise ValueError(f"names {name!r}, which is not an epuck-swarm type")
    obj: Any = importlib.import_module(module)
    for part in qual.split("."):
        obj = getattr(obj, part)
    return obj


_PLAIN = (bool, int, float, str)


@functools.cache
def _layout(cls: type) -> tuple[frozenset[str], tuple[str, ...]]:
    """A class's derived attributes (not saved) and its slots."""
    slots = tuple(s for c in cls.__mro__ for s in getattr(c, "__slots__", ()))
    return frozenset(getattr(cls, "CHECKPOINT_DERIVED", ())), slots


class _Writer:
    """Turns the state of live objects into a JSON tree and a list of arrays."""

    def __init__(self) -> None:
        self.arrays: list[np.ndarray] = []
        self._ids: dict[int, int] = {}
        self._keep: list[Any] = []  # the objects whose ids are memoised stay alive
        self._by_type: dict[type, Any] = {}
        #: Every list of floats (a robot's block of draws), as one array at the end.
        self.floats: list[float] = []
        self._enums: dict[enum.Enum, Any] = {}

    def value(self, v: Any) -> Any:
        if v is None or type(v) in _PLAIN:  # JSON writes a float exactly (shortest repr)
            return v
        write = self._by_type.get(type(v))
        if write is None:
            write = self._by_type[type(v)] = self._writer_of(v)
        return write(v)

    def _writer_of(self, v: Any) -> Any:
        """How values of ``type(v)`` are written (decided once per type)."""
        if isinstance(v, enum.Enum):
            return self._enum
        if isinstance(v, np.ndarray):
            return self._array
        if isinstance(v, np.generic):
            return lambda x: {"np": x.dtype.str, "v": self.value(x.item())}
        if isinstance(v, tuple) and hasattr(v, "_fields"):
            return lambda x: {"n": _name(type(x)), "f": [self.value(y) for y in x]}
        if isinstance(v, tuple):
            return lambda x: {"t": [self.value(y) for y in x]}
        if isinstance(v, list):
            return self._list
        if isinstance(v, frozenset | set):
            tag = "fs" if isinstance(v, frozenset) else "s"
            return lambda x: {tag: sorted((self.value(y) for y in x), key=json.dumps)}
        if isinstance(v, dict):
            return self._dict
        if isinstance(v, np.random.Generator):
            # its state is plain JSON already (names and integers)
            return lambda x: {"g": type(x.bit_generator).__name__, "st": x.bit_generator.state}
        if callable(v) and hasattr(v, "__qualname__") and not hasattr(v, "__self__"):
            return lambda x: {"fn": f"{x.__module__}:{x.__qualname__}"}
        return self.obj

    def _enum(self, v: enum.Enum) -> Any:
        node = self._enums.get(v)
        if node is None:
            node = self._enums[v] = {"e": _name(type(v)), "v": self.value(v.value)}
        return node

    def _array(self, v: np.ndarray) -> Any:
        if v.dtype.hasobject:
            raise TypeError("an object array cannot be checkpointed")
        self.arrays.append(np.ascontiguousarray(v))
        return {"a": len(self.arrays) - 1}

    def _list(self, v: list) -> Any:
        if v and all(type(x) is float for x in v):  # a block of draws: into the float pool
            start = len(self.floats)
            self.floats.extend(v)
            return {"lf": [start, len(v)]}
        return {"l": [self.value(x) for x in v]}

    def _dict(self, v: dict) -> Any:
        pairs = [[self.value(k), self.value(x)] for k, x in v.items()]
        if isinstance(v, collections.Counter):
            return {"C": pairs}
        if isinstance(v, collections.defaultdict):
            factory = getattr(v.default_factory, "__name__", "")
            if factory not in _BUILTIN_FACTORIES:
                raise TypeError(f"a defaultdict of {factory!r} cannot be checkpointed")
            return {"dd": factory, "d": pairs}
        return {"d": pairs}

    def obj(self, o: Any) -> Any:
        key = id(o)
        if key in self._ids:
            return {"ref": self._ids[key]}
        if not (type(o).__module__.startswith(TRUSTED) or _own(type(o).__module__)):
            raise TypeError(f"{_name(type(o))} cannot be checkpointed")
        self._ids[key] = len(self._ids)
        self._keep.append(o)
        node: dict[str, Any] = {"o": _name(type(o)), "id": self._ids[key]}
        cls: Any = type(o)
        derived, slots = _layout(cls)
        attrs = dict(getattr(o, "__dict__", {}))
        for slot in slots:
            if hasattr(o, slot):
                attrs[slot] = getattr(o, slot)
        node["s"] = {k: self.value(v) for k, v in attrs.items() if k not in derived}
        if hasattr(o, "checkpoint_state"):
            node["x"] = self.value(o.checkpoint_state())
        return node


class _Reader:
    """Rebuilds values from a JSON tree, laying objects over a fresh trial's where it can."""

    def __init__(self, arrays: list[np.ndarray]) -> None:
        self.arrays = arrays
        self.floats = arrays[-1] if arrays else np.zeros(0)  # the float pool (``_Writer``)
        self._objects: dict[int, Any] = {}

    def value(self, node: Any, fresh: Any = None) -> Any:
        if node is None or type(node) in _PLAIN:
            return node
        if not isinstance(node, dict) or len(node) == 0:
            raise ValueError("holds a value of no known form")
        tag = next(iter(node))
        if tag == "e":
            return _trusted(node["e"])(self.value(node["v"]))
        if tag == "a":
            return self.arrays[int(node["a"])].copy()
        if tag == "np":
            return np.dtype(node["np"]).type(self.value(node["v"]))
        if tag == "n":
            return _trusted(node["n"])(*(self.value(x) for x in node["f"]))
        if tag == "t":
            return tuple(self.value(x) for x in node["t"])
        if tag == "lf":
            start, n = (int(x) for x in node["lf"])
            if not 0 <= start <= start + n <= self.floats.size:
                raise ValueError("holds a list of floats outside its pool")
            return self.floats[start : start + n].tolist()
        if tag == "l":
            items = node["l"]
            if isinstance(fresh, list) and len(fresh) == len(items):
                return [self.value(x, f) for x, f in zip(items, fresh, strict=True)]
            return [self.value(x) for x in items]
        if tag in ("s", "fs"):
            items = (self.value(x) for x in node[tag])
            return set(items) if tag == "s" else frozenset(items)
        if tag in ("d", "C", "dd"):
            pairs = ((self.value(k), self.value(v)) for k, v in node["d" if tag == "dd" else tag])
            if tag == "C":
                return collections.Counter(dict(pairs))
            if tag == "dd":
                return collections.defaultdict(_BUILTIN_FACTORIES[node["dd"]], pairs)
            return dict(pairs)
        if tag == "g":
            if node["g"] not in _BIT_GENERATORS:
                raise ValueError(f"names the bit generator {node['g']!r}")
            state = node["st"]
            if not isinstance(state, dict):
                raise ValueError("holds a generator without a state")
            if (
                isinstance(fresh, np.random.Generator)
                and type(fresh.bit_generator).__name__ == (node["g"])
            ):
                fresh.bit_generator.state = state  # the same object: shared by reference
                return fresh
            gen = np.random.Generator(getattr(np.random, node["g"])())
            gen.bit_generator.state = state
            return gen
        if tag == "fn":
            fn_module = str(node["fn"]).partition(":")[0]
            if not (str(node["fn"]).startswith(HANDLERS) or _own(fn_module)):
                raise ValueError(f"names the function {node['fn']!r}, not a controller's")
            fn = _trusted(node["fn"])
            if not callable(fn):
                raise ValueError(f"names {node['fn']!r}, which is no function")
            return fn
        if tag == "ref":
            return self._objects[int(node["ref"])]
        if tag == "o":
            return self.obj(node, fresh)
        raise ValueError(f"holds a value tagged {tag!r}")

    def obj(self, node: dict[str, Any], fresh: Any) -> Any:
        cls: Any = _trusted(node["o"])
        if not isinstance(cls, type):
            raise ValueError(f"names {node['o']!r}, which is no class")
        o: Any
        if type(fresh) is cls:
            o = fresh  # keep what the configuration rebuilt (its CHECKPOINT_DERIVED parts)
        elif getattr(cls, "CHECKPOINT_DERIVED", ()) or hasattr(cls, "restore_state"):
            raise ValueError(f"holds a {node['o']} where the trial has no such object")
        else:
            o = object.__new__(cls)
        self._objects[int(node["id"])] = o
        for k, v in node["s"].items():
            old = getattr(o, k, None)
            object.__setattr__(o, k, self.value(v, old))
        if hasattr(o, "restore_state"):  # what the class saves itself, or None
            o.restore_state(self.value(node["x"]) if "x" in node else None)
        return o


@dataclass(frozen=True)
class Checkpoint:
    """A loaded checkpoint, not yet rebuilt into a trial.

    Attributes:
        header: format, package version, ``spec`` (the RunSpec's fields), ``seed``,
            ``robots``, ``t`` and ``every`` (the cadence).
        state: the trial's state tree.
        arrays: the arrays the tree refers to.
        path: where it was read from.
    """

    header: dict[str, Any]
    state: dict[str, Any]
    arrays: list[np.ndarray]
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


def saved(observer: Any) -> bool:
    """Whether a checkpoint holds this observer (its class sets ``CHECKPOINT``)."""
    return getattr(type(observer), "CHECKPOINT", False)


def capture(trial: Any, every: int = 0) -> bytes:
    """The zipped bytes of ``trial``'s checkpoint now.

    ``every`` is the cadence its run writes checkpoints at (0: none): a continuous run
    rebuilds its space at each checkpoint, so a resumed run must rebuild at the same steps
    to be the same run (:attr:`Checkpoint.every`).
    """
    w = _Writer()
    observers = [o for o in trial.observers if saved(o)]
    with _owning(trial.plan.controller):
        state = {
            "t": trial.t,
            # the path the trial took: the swarm program's (its columns live in the program
            # the controllers' views refer to) or the per-robot controllers'
            "path": "robots" if trial.program is None else "swarm",
            "backend": w.obj(trial.backend),
            "controllers": w.value(list(trial.controllers)),
            "observers": w.value(observers),
        }
    w.arrays.append(np.array(w.floats, dtype=np.float64))  # the float pool, always last
    header = {
        "kind": KIND,
        "format": FORMAT,
        "version": __version__,
        "spec": spec_fields(trial.spec),
        "seed": trial.seed,
        "robots": trial.backend.n_robots,
        "t": trial.t,
        "every": int(every),
    }
    body = json.dumps(state, separators=(",", ":")).encode()
    arrays = io.BytesIO()
    for a in w.arrays:
        np.lib.format.write_array(arrays, a, allow_pickle=False)
    header["arrays"] = len(w.arrays)
    header["sha256"] = _digest(header, body, arrays.getvalue())
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as z:  # stored: deflate cost a third of a write
        for name, data in (
            ("header.json", json.dumps(header, indent=1).encode()),
            ("state.json", body),
            ("arrays.npy", arrays.getvalue()),
        ):
            # A fixed date: the same state always gives the same bytes.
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


def load(path: str | Path, field: str = "--resume") -> Checkpoint:
    """Read and check a checkpoint; every problem is a one-line ConfigError naming ``field``."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(field, str(path), "an existing checkpoint file (step_<t>.ckpt)")
    return parse(path.read_bytes(), path, field)


def peek(path: str | Path, field: str = "--resume") -> Checkpoint:
    """A checkpoint checked whole but read only as far as its header (``state`` empty).

    What a design asks of its ``from`` checkpoints each time it lists its configurations:
    kept per file and modification time, so the state is not decoded again and again.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(field, str(path), "an existing checkpoint file (step_<t>.ckpt)")
    return _header(str(path), path.stat().st_mtime_ns, field)


@functools.lru_cache(maxsize=256)
def _header(path: str, mtime_ns: int, field: str) -> Checkpoint:
    return parse(Path(path).read_bytes(), Path(path), field, whole=False)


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
            if not set(_MEMBERS) <= set(z.namelist()):
                raise bad("is a zip without a checkpoint's members")
            header = json.loads(z.read("header.json"))
            body = z.read("state.json")
            arrays_bytes = z.read("arrays.npy")
    except ConfigError:
        raise
    except Exception as e:  # noqa: BLE001  (zip, zlib, struct and JSON errors alike)
        raise bad(f"cannot be read ({type(e).__name__}: truncated or corrupt)") from None
    if not isinstance(header, dict) or header.get("kind") != KIND:
        raise bad("is not one (no epuck-swarm header)")
    if header.get("format") != FORMAT or header.get("version") != __version__:
        raise bad(
            f"was written by format {header.get('format')} of version {header.get('version')}; "
            f"this is format {FORMAT} of version {__version__}"
        )
    if _digest(header, body, arrays_bytes) != header.get("sha256"):
        raise bad("does not match its checksum (corrupt)")
    every = header.get("every")
    if isinstance(every, bool) or not isinstance(every, int) or every < 0:
        raise bad(f"records the cadence {every!r}, not a whole number of steps")
    if not whole:
        return Checkpoint(header, {}, [], path)
    try:
        state = json.loads(body)
        stream = io.BytesIO(arrays_bytes)
        arrays = [
            np.lib.format.read_array(stream, allow_pickle=False)
            for _ in range(int(header["arrays"]))
        ]
    except Exception as e:  # noqa: BLE001
        raise bad(f"cannot be read ({type(e).__name__})") from None
    if not isinstance(state, dict):
        raise bad("holds no trial state")
    return Checkpoint(header, state, arrays, path)


def restore(ck: Checkpoint, observers: Any = (), spec: Any = None) -> Any:
    """The trial of ``ck``, rebuilt from its configuration and laid over with its state.

    Args:
        ck: a loaded checkpoint.
        observers: observers to attach that are not in the checkpoint (a viewer, painters).
        spec: the run spec to go on with: a branch's (:func:`branch_spec`); None: the
            checkpoint's own.
    """
    from .plan import resolve

    plan = resolve(
        spec if spec is not None else ck.spec(),
        int(ck.header["seed"]),
        n_robots=int(ck.header["robots"]),
    )
    return rebuild(plan, ck.state, ck.arrays, observers, where=str(ck.path))


def continued(trial: Any, ck: Checkpoint) -> Any:
    """The trial a running ``trial`` goes on as after writing ``ck``: rebuilt from it.

    Its plan (world, swarm) is the running trial's; the observers a checkpoint does not
    hold (a viewer, painters) carry on.
    """
    return rebuild(
        trial.plan,
        ck.state,
        ck.arrays,
        [o for o in trial.observers if not saved(o)],
        str(ck.path),
    )


def rebuild(
    plan: Any,
    state: dict[str, Any],
    arrays: list[np.ndarray],
    observers: Any = (),
    where: str = "checkpoint",
) -> Any:
    """A fresh trial of ``plan`` with ``state`` laid over it.

    The saved observers are laid over the fresh trial's own (its fault injector) or a fresh
    recorder, and listed in ``trial.restored``; a fresh one the checkpoint lacks (a fault
    injector of a branch that adds faults) stays, to be started by ``Trial.run``; then
    ``observers``.
    """
    from .recorder import Recorder
    from .trial import Trial

    per_robot = state.get("path") == "robots"
    trial = Trial.build(plan, observers=[], per_robot=per_robot)
    own = {type(o): o for o in trial.observers}
    r = _Reader(arrays)
    try:
        with _owning(plan.controller):
            node = state["observers"]
            fresh = [_fresh_observer(item, own, plan.record_every) for item in node["l"]]
            restored = r.value(node, fresh)
            trial.backend = r.obj(state["backend"], trial.backend)
            trial.controllers = r.value(state["controllers"], trial.controllers)
            trial.t = int(state["t"])
    except (ValueError, TypeError, KeyError, IndexError, AttributeError, ImportError) as e:
        raise ConfigError("--resume", where, f"an epuck-swarm checkpoint; this one {e}") from None
    if len(trial.controllers) != trial.backend.n_robots or not all(map(saved, restored)):
        raise ConfigError("--resume", where, "a checkpoint whose swarm matches its backend")
    if not any(isinstance(o, Recorder) for o in restored):
        raise ConfigError("--resume", where, "a checkpoint with a recorder")
    ids = {id(o) for o in restored}
    extra = [o for o in trial.observers if id(o) not in ids]
    trial.observers = [*restored, *extra, *observers]
    trial.restored = list(restored)
    return trial


def _fresh_observer(item: Any, own: dict[type, Any], record_every: int) -> Any:
    """The fresh object a saved observer is laid over: the trial's own, or a new recorder."""
    from .recorder import Recorder

    name = item.get("o", "") if isinstance(item, dict) else ""
    cls: Any = _trusted(name) if name else None
    if cls is Recorder:
        return own.get(Recorder) or Recorder(record_every)
    return own.get(cls)


#: What a branch (``run --from``) may change: the faults, the noise and the length.
BRANCHABLE = {
    "faults": None,  # every field
    "sensors": ("proximity_noise",),
    "physics": ("odometry_noise",),
}


def branchable(section: str, name: str) -> bool:
    """Whether a branch may change parameter ``section.name`` (:data:`BRANCHABLE`)."""
    names = BRANCHABLE.get(section, ())
    return names is None or name in names


#: The fields a branch may change, in words (for the errors that refuse the others).
BRANCHABLE_TEXT = ", ".join(
    f"{s}.*" if names is None else ", ".join(f"{s}.{n}" for n in names)
    for s, names in BRANCHABLE.items()
)


def branch_spec(ck: Checkpoint, params: dict[str, dict[str, Any]], steps: int | None) -> Any:
    """The RunSpec of a branch of ``ck`` with ``params`` and ``steps`` changed.

    Raises:
        ConfigError: naming the first field a branch may not change, or a fault that cannot
            strike any more (its step is past, or its robots were chosen at step 0).
    """
    base = ck.spec()
    for section, values in params.items():
        for name in values:
            if not branchable(section, name):
                raise ConfigError(
                    f"{section}.{name}",
                    values[name],
                    f"a field a branch may change: {BRANCHABLE_TEXT} or --steps (a branch "
                    "keeps its checkpoint's world, swarm and algorithm)",
                )
    merged = {s: dict(v) for s, v in base.params.items()}
    for section, values in params.items():
        merged.setdefault(section, {}).update(values)
    t = ck.t
    if steps is not None and steps <= t:
        raise ConfigError("--steps", steps, f"more than the checkpoint's {t} steps")
    spec = base.replace(params=merged, steps=base.steps if steps is None else steps)
    old, new = base.faults(), spec.faults()
    if new.faulty_scout_fraction != old.faulty_scout_fraction and old.active:
        raise ConfigError(
            "faults.faulty_scout_fraction",
            new.faulty_scout_fraction,
            f"{old.faulty_scout_fraction:g}, the checkpoint's (faulty scouts are chosen at step 0)",
        )
    if new.destroy_fraction > 0 and new != old and new.destroy_step <= t:
        raise ConfigError(
            "faults.destroy_step",
            new.destroy_step,
            f"a step after the checkpoint's {t} (a branch's faults strike after it starts)",
        )
    if old.destroy_fraction > 0 and old.destroy_step <= t and new != old:
        raise ConfigError(
            "faults",
            params.get("faults", {}),
            f"unchanged: the checkpoint's destruction struck at step {old.destroy_step}",
        )
    return spec
