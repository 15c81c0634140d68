"""How controller code is reached: installed entry points, Python files, module paths.

The mechanics only (reading metadata, importing a file, hashing it); what is found and what a
name means is the registry's (:mod:`epuck_swarm.registry`), which is the one place that asks.
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import importlib.metadata
import importlib.util
import sys
import traceback
from pathlib import Path
from types import ModuleType
from typing import Any

#: The entry-point group an installed package declares its controllers in
#: (``[project.entry-points."epuck_swarm.controllers"]`` in its pyproject.toml).
GROUP = "epuck_swarm.controllers"


def sha256_of(data: bytes) -> str:
    """The SHA-256 of ``data`` in hex: what a result records of the code that made it."""
    return hashlib.sha256(data).hexdigest()


def file_digest(path: str | Path | None) -> str | None:
    """The SHA-256 of the file at ``path``, or None if there is none to read."""
    if path is None:
        return None
    try:
        return sha256_of(Path(path).read_bytes())
    except OSError:
        return None


@functools.cache
def entry_points() -> tuple[importlib.metadata.EntryPoint, ...]:
    """Every entry point of :data:`GROUP` in this environment, read once per process.

    Reading the installed packages' metadata imports none of them.
    """
    return tuple(importlib.metadata.entry_points(group=GROUP))


def package_of(ep: importlib.metadata.EntryPoint) -> str:
    """The distribution that declares ``ep``, as ``name version`` (``?`` if unknown)."""
    dist = ep.dist
    if dist is None:
        return "?"
    return f"{dist.metadata['Name']} {dist.version}"


def is_file_ref(ref: str) -> bool:
    """Whether a ``--controller`` value names a Python file (it ends in ``.py``)."""
    return ref.endswith(".py")


def is_module_ref(ref: str) -> bool:
    """Whether a ``--controller`` value is ``module:attr`` (a module path and a name in it)."""
    module, sep, attr = ref.partition(":")
    return bool(sep and module and attr) and not is_file_ref(ref)


class ImportFailed(Exception):
    """Importing a user's controller code raised: one line says what and where."""


def _where(error: BaseException, path: str) -> str:
    """``line N`` of the last frame of ``error``'s traceback that lies in ``path``."""
    lines = [f.lineno for f in traceback.extract_tb(error.__traceback__) if f.filename == path]
    if isinstance(error, SyntaxError) and error.filename == path:
        lines.append(error.lineno or 0)
    return f" (line {lines[-1]})" if lines else ""


def import_file(path: Path, name: str) -> ModuleType:
    """Execute the Python file ``path`` as the module ``name`` (kept in ``sys.modules``).

    The module must stay in ``sys.modules`` under its name: a parameter dataclass's type
    hints (``from __future__ import annotations``) are resolved through it.

    Raises:
        ImportFailed: the file raised while it was executed (syntax errors included).
    """
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ImportFailed(f"{path} cannot be imported as a Python module")
    module = importlib.util.module_from_spec(spec)
    before = sys.modules.get(name)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except Exception as e:  # noqa: BLE001  (the user's code: any error is theirs, in one line)
        if before is None:
            sys.modules.pop(name, None)
        else:
            sys.modules[name] = before
        detail = str(e).splitlines()[0] if str(e) else ""
        raise ImportFailed(
            f"importing it raised {type(e).__name__}{': ' + detail if detail else ''}"
            f"{_where(e, str(path))}"
        ) from e
    return module


def import_attr(ref: str) -> tuple[Any, ModuleType]:
    """The object ``attr`` of ``module:attr``, and its module.

    Raises:
        ImportFailed: the module is not importable or has no such attribute.
    """
    module_name, _, attr = ref.partition(":")
    try:
        module = importlib.import_module(module_name)
    except Exception as e:  # noqa: BLE001
        detail = str(e).splitlines()[0] if str(e) else ""
        raise ImportFailed(f"importing {module_name} raised {type(e).__name__}: {detail}") from e
    obj: Any = module
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ImportFailed(f"{module_name} has no attribute {attr}")
        obj = getattr(obj, part)
    return obj, module
