"""Atomic writes (epuck_swarm/files.py)."""

from __future__ import annotations

import os

import pytest

from epuck_swarm import files


def _leftovers(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(files.TMP_SUFFIX))


def test_write_creates_the_folder_and_replaces_the_file(tmp_path):
    path = tmp_path / "a" / "b" / "out.bin"
    assert files.write_bytes(path, b"one") == path
    assert path.read_bytes() == b"one"
    files.write_text(path, "twö\n")
    assert path.read_text(encoding="utf-8") == "twö\n"
    assert _leftovers(path.parent) == []


def test_a_failed_write_leaves_the_old_file_and_no_temporary_file(tmp_path):
    path = tmp_path / "out.txt"
    files.write_text(path, "old")
    seen = []

    def half(f):
        f.write(b"half of the new")
        seen.extend(_leftovers(tmp_path))
        raise RuntimeError("killed mid-write")

    with pytest.raises(RuntimeError, match="killed mid-write"):
        files.write_with(path, half)
    assert path.read_text() == "old"
    assert _leftovers(tmp_path) == []
    # while it was written, the temporary file was beside the target and matched the
    # pattern that the sweep and the tuner clear after a kill
    assert len(seen) == 1 and list(tmp_path.glob(".*.tmp")) == []
    assert seen[0].startswith(".out.txt.")


def test_a_failed_rename_leaves_the_old_file_and_no_temporary_file(tmp_path, monkeypatch):
    path = tmp_path / "out.bin"
    files.write_bytes(path, b"old")

    def refuse(src, dst):
        raise OSError("no rename today")

    monkeypatch.setattr(os, "replace", refuse)
    with pytest.raises(OSError, match="no rename today"):
        files.write_bytes(path, b"new")
    assert path.read_bytes() == b"old"
    assert _leftovers(tmp_path) == []


def test_a_failed_first_write_leaves_nothing(tmp_path):
    path = tmp_path / "new.bin"
    with pytest.raises(ZeroDivisionError):
        files.write_with(path, lambda f: 1 / 0)
    assert list(tmp_path.iterdir()) == []


def test_the_data_is_synced_before_the_rename(tmp_path, monkeypatch):
    order = []
    real_fsync, real_replace = os.fsync, os.replace
    monkeypatch.setattr(os, "fsync", lambda fd: (order.append("fsync"), real_fsync(fd)))
    monkeypatch.setattr(os, "replace", lambda a, b: (order.append("replace"), real_replace(a, b)))
    files.write_bytes(tmp_path / "x", b"data")
    assert order == ["fsync", "replace"]


def test_a_new_file_gets_the_umask_mode(tmp_path):
    old = os.umask(0o027)
    try:
        files.write_bytes(tmp_path / "x", b"")
    finally:
        os.umask(old)
    assert (tmp_path / "x").stat().st_mode & 0o777 == 0o640
