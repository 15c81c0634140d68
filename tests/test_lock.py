"""One writer per results directory: a second sweep, compare or tune is refused at once naming
the holder; a lock left by a killed process does not block a restart."""

from __future__ import annotations

import errno
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from epuck_swarm import lock
from epuck_swarm.cli import main
from epuck_swarm.errors import ConfigError

HOLD = """
import sys, time
from epuck_swarm.lock import hold
with hold(sys.argv[1], "sweep"):
    print("held", flush=True)
    time.sleep(600)
"""


def holder_process(directory: Path) -> subprocess.Popen:
    """Another process holding ``directory``'s lock (until it is killed)."""
    proc = subprocess.Popen(
        [sys.executable, "-c", HOLD, str(directory)], stdout=subprocess.PIPE, text=True
    )
    assert proc.stdout is not None and proc.stdout.readline().strip() == "held"
    return proc


def test_a_second_writer_is_refused_naming_the_holder(tmp_path):
    proc = holder_process(tmp_path)
    try:
        with pytest.raises(ConfigError) as e, lock.hold(tmp_path, "tune"):
            pass
        message = str(e.value)
        assert e.value.field == "--out" and "\n" not in message
        assert f"sweep (pid {proc.pid} on {socket.gethostname()}, since " in message
    finally:
        proc.kill()
        proc.wait()


def test_a_lock_left_by_a_killed_process_does_not_block(tmp_path):
    proc = holder_process(tmp_path)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    stale = lock.read_holder(tmp_path)
    assert stale is not None and stale.pid == proc.pid and not stale.alive()
    with lock.hold(tmp_path, "sweep") as me:
        assert lock.read_holder(tmp_path) == me and me.pid == os.getpid()
    assert lock.read_holder(tmp_path) is None  # freed on the way out


def test_where_the_file_system_takes_no_locks_the_record_decides(tmp_path, monkeypatch):
    import fcntl

    def no_locks(fd, op):
        raise OSError(errno.ENOLCK, "No locks available")

    monkeypatch.setattr(fcntl, "flock", no_locks)
    record = tmp_path / lock.LOCK
    here = socket.gethostname()
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"])
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    try:
        cases = [(sleeper.pid, here, True), (dead.pid, here, False), (1, "elsewhere", True)]
        for pid, host, blocks in cases:
            record.write_text(
                json.dumps({"command": "sweep", "pid": pid, "host": host, "since": "t"})
            )
            if blocks:
                with pytest.raises(ConfigError, match="takes no locks") as e:
                    with lock.hold(tmp_path, "sweep"):
                        pass
                assert f"pid {pid} on {host}" in str(e.value)
                assert ("delete" in str(e.value)) == (host != here)
            else:
                with lock.hold(tmp_path, "sweep") as me:
                    assert me.pid == os.getpid()
    finally:
        sleeper.kill()
        sleeper.wait()


DESIGN = 'runs = 50\nsteps = 20000\n[factors]\nbackend = ["grid"]\nsize = [12]\n'


@pytest.mark.slow
def test_a_second_sweep_on_a_busy_directory_stops_at_once(tmp_path, capsys):
    design = tmp_path / "d.toml"
    design.write_text(DESIGN)
    out = tmp_path / "o"
    first = subprocess.Popen(
        [sys.executable, "-m", "epuck_swarm", "sweep", str(design), "--out", str(out),
         "--workers", "1", "--quiet"],
        stderr=subprocess.PIPE,
        text=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        while lock.read_holder(out) is None:
            assert first.poll() is None and time.monotonic() < deadline, first.stderr
            time.sleep(0.1)
        for argv in (
            ["sweep", str(design), "--out", str(out), "--workers", "1"],
            ["compare", str(design), "--out", str(out), "--workers", "1"],
        ):
            t0 = time.monotonic()
            assert main(argv) == 2
            (line,) = capsys.readouterr().err.strip().splitlines()
            assert time.monotonic() - t0 < 10  # at once, not after a run
            assert line.startswith(f"epuck-swarm: error: --out: '{out}'")
            assert f"sweep (pid {first.pid} on {socket.gethostname()}, since " in line
    finally:
        first.kill()  # SIGKILL: the lock must not outlive it
        first.wait()
    small = tmp_path / "small.toml"
    small.write_text('runs = 1\nsteps = 3\n[factors]\nbackend = ["grid"]\nsize = [12]\n')
    assert main(["sweep", str(small), "--out", str(out), "--workers", "1", "--quiet"]) == 0
