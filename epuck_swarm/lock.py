"""One writer per results directory: a lock that names its holder, and frees itself on a kill.

A sweep, ``compare DESIGN`` and ``tune`` hold ``<DIR>/.epuck-swarm.lock`` while they run. The
lock is the kernel's (``flock``), so a process killed in any way, SIGKILL included, leaves no
lock behind; the file's content is a record of the holder (command, PID, host, start time)
for the one-line refusal a second writer gets. The record is emptied when the holder ends;
the file stays (deleting it would let a process that opened it before the deletion lock a
file no one else sees).

Where the file system refuses locks (``flock`` fails with ENOLCK, EOPNOTSUPP and the like:
some network file systems), the record alone decides: a holder on this host whose PID is
alive blocks, one whose PID is gone is taken over, and one on another host blocks until the
record is removed by hand (this host cannot see whether it lives); two writers starting in
the same instant can then both pass. Where locks work on each host but do not reach across
hosts, a second writer on another host gets the lock; it then finds the first one's record,
takes it over and says so on stderr, since it cannot tell a dead holder from a live one
there (docs/sweeps.md).
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import socket
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from .errors import ConfigError

#: The lock file of a results directory.
LOCK = ".epuck-swarm.lock"
#: ``flock`` errors that mean the file system does not lock (rather than that someone holds it).
NO_LOCKS = {errno.ENOLCK, errno.EOPNOTSUPP, errno.ENOSYS, errno.EINVAL}


@dataclass(frozen=True)
class Holder:
    """Who holds a results directory.

    Attributes:
        command: the command that holds it (sweep, compare, tune).
        pid: its process id.
        host: the host it runs on.
        since: when it took the lock (local time, ISO 8601).
    """

    command: str
    pid: int
    host: str
    since: str

    def text(self) -> str:
        """The holder in words, for errors."""
        return f"{self.command} (pid {self.pid} on {self.host}, since {self.since})"

    def alive(self) -> bool:
        """Whether its process still runs, as far as this host can tell (another host's: yes)."""
        if self.host != socket.gethostname():
            return True
        try:
            os.kill(self.pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:  # someone else's process: it exists
            return True
        return True


def read_holder(directory: str | os.PathLike) -> Holder | None:
    """The record of ``directory``'s lock file, or None if it holds none (or no valid one)."""
    try:
        text = (Path(directory) / LOCK).read_text(encoding="utf-8")
    except OSError:
        return None
    return _parse(text)


def _parse(text: str) -> Holder | None:
    try:
        d = json.loads(text)
        return Holder(str(d["command"]), int(d["pid"]), str(d["host"]), str(d["since"]))
    except (ValueError, KeyError, TypeError):
        return None


def _refusal(directory: Path, field: str, holder: Holder | None, extra: str = "") -> ConfigError:
    who = holder.text() if holder is not None else "another epuck-swarm process"
    return ConfigError(
        field,
        str(directory),
        f"a directory no other epuck-swarm process writes to; {who} holds it{extra}",
    )


@contextlib.contextmanager
def hold(directory: str | os.PathLike, command: str, field: str = "--out") -> Iterator[Holder]:
    """Hold ``directory``'s lock while inside: the one writer of its results.

    Args:
        directory: the results directory (created if missing).
        command: what holds it, for the record (sweep, compare, tune).
        field: how the command line names the directory, for the refusal.

    Yields:
        This process's record.

    Raises:
        ConfigError: naming ``field``, the directory and its holder, when another process
            holds it (at once: a second writer never waits).
    """
    import fcntl

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / LOCK
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        locks = True
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise _refusal(directory, field, _parse(_read(fd))) from None
        except OSError as e:
            if e.errno not in NO_LOCKS:
                raise
            locks = False  # the record alone decides
        old = _parse(_read(fd))
        if old is not None and old.pid != os.getpid():
            if not locks and old.alive():
                remove = (
                    "" if old.host == socket.gethostname() else f"; if it is gone, delete {path}"
                )
                raise _refusal(directory, field, old, f" (this file system takes no locks{remove})")
            if locks and old.host != socket.gethostname():
                print(
                    f"warning: {directory}: took over the lock of {old.text()}: its process "
                    "no longer holds it, or this file system's locks do not reach across "
                    "hosts (then stop one of the two)",
                    file=sys.stderr,
                )
        me = Holder(
            command,
            os.getpid(),
            socket.gethostname(),
            time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        )
        _write(fd, json.dumps(me.__dict__) + "\n")
        try:
            yield me
        finally:
            _write(fd, "")  # free: a record of no one
    finally:
        os.close(fd)  # releases the lock


def _read(fd: int) -> str:
    os.lseek(fd, 0, os.SEEK_SET)
    chunks = []
    while chunk := os.read(fd, 65536):
        chunks.append(chunk)
    return b"".join(chunks).decode("utf-8", errors="replace")


def _write(fd: int, text: str) -> None:
    os.lseek(fd, 0, os.SEEK_SET)
    os.ftruncate(fd, 0)
    os.write(fd, text.encode("utf-8"))
    os.fsync(fd)
