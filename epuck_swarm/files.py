"""Files written whole: atomic replacement (a temporary file, fsync, a rename) and TOML text.

A reader, a crash or a killed process sees either the old file or the new one, never half
of one. The temporary file sits beside the target (a rename is atomic only within one file
system), is named ``.<name>.<random>.tmp`` (the pattern the sweep and the tuner clear after
a kill) and is removed when the write fails. A new file gets the mode a plain ``open`` would
give it (0o666 less the umask).
"""

from __future__ import annotations

import os
import secrets
import tempfile
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any, BinaryIO

import tomli_w

#: A temporary file's name: ``.<target name>.<random hex>.tmp``.
TMP_SUFFIX = ".tmp"


def _create_temporary(path: Path) -> tuple[int, Path]:
    """An open descriptor on a new, empty temporary file beside ``path``."""
    while True:
        tmp = path.with_name(f".{path.name}.{secrets.token_hex(4)}{TMP_SUFFIX}")
        try:
            return os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666), tmp
        except FileExistsError:  # pragma: no cover - 32 random bits collided
            continue


def write_with(path: str | os.PathLike, write: Callable[[BinaryIO], object]) -> Path:
    """Replace ``path`` atomically with what ``write`` writes to the binary file it is given.

    Args:
        path: the file to (re)write; its folder is created if needed.
        write: called once with the open temporary file; whatever it raises leaves ``path``
            as it was and no temporary file behind.

    Returns:
        ``path`` as a Path.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = _create_temporary(path)
    except OSError as e:  # named by the file asked for, not by its temporary's name
        raise type(e)(e.errno, e.strerror or str(e), str(path)) from None
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as e:
        tmp.unlink(missing_ok=True)
        if e.filename is not None and str(e.filename) == str(tmp):
            raise type(e)(e.errno, e.strerror or str(e), str(path)) from None
        raise
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def unwritable(directory: str | os.PathLike) -> str | None:
    """Why no file could be written in ``directory``, or None if one can.

    A directory not yet there counts as the nearest one above it that exists (the missing
    ones are created when the file is written). The test is a real one: a temporary file is
    created and removed there (permission bits do not tell root, a read-only mount or
    ``/proc`` apart).
    """
    d = Path(directory).absolute()
    while not d.exists() and d != d.parent:
        d = d.parent
    if not d.is_dir():
        return f"{d} is not a directory"
    try:
        fd, tmp = tempfile.mkstemp(dir=d, prefix=".probe.", suffix=TMP_SUFFIX)
    except OSError as e:
        return f"{d}: {e.strerror or e}"
    os.close(fd)
    os.unlink(tmp)
    return None


def write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Replace ``path`` atomically with ``data``."""
    return write_with(path, lambda f: f.write(data))


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Replace ``path`` atomically with ``text`` in UTF-8."""
    return write_bytes(path, text.encode("utf-8"))


def toml_text(data: Mapping[str, Any], comments: Iterable[str] = ()) -> str:
    """``data`` as a TOML document (tomli-w), after ``comments`` as ``# `` lines.

    Scalars come before tables, then tables in the mapping's order; floats are written in
    full precision, so ``tomllib.loads`` gives ``data`` back.
    """
    header = "".join(f"# {line}\n" if line else "#\n" for line in comments)
    return header + tomli_w.dumps(data)


def toml_scalar(value: Any) -> str:
    """One value as TOML, the right-hand side of ``key = value``."""
    return tomli_w.dumps({"v": value}).removeprefix("v = ").rstrip("\n")
