"""Atomic writes and TOML text (epuck_swarm/files.py)."""

from __future__ import annotations

import datetime
import math
import os
import tomllib

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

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


def test_toml_text_has_the_comments_first_and_loads_back():
    data = {"a": 1, "b": 0.1, "s": 'quote " é', "t": {"x": [1, 2]}}
    text = files.toml_text(data, ["first line", "", "third"])
    assert text.startswith("# first line\n#\n# third\n")
    assert tomllib.loads(text) == data


def test_toml_scalar():
    assert files.toml_scalar(True) == "true"
    assert files.toml_scalar(0.1) == "0.1"
    assert files.toml_scalar(1e-7) == "1e-07"
    assert files.toml_scalar('a "b"') == '"a \\"b\\""'


_scalars = (
    st.booleans()
    | st.integers(min_value=-(2**63), max_value=2**63 - 1)
    | st.floats(allow_nan=False)
    | st.text()
    | st.dates(min_value=datetime.date(1, 1, 1))
)
_values = st.recursive(
    _scalars,
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(), inner, max_size=4),
    max_leaves=12,
)


@settings(max_examples=100, deadline=None)
@given(st.dictionaries(st.text(), _values, max_size=6))
def test_what_is_written_loads_back_to_the_same_dict(data):
    back = tomllib.loads(files.toml_text(data))
    assert back == data
    # floats keep every bit (the sign of a zero too)
    for key, value in data.items():
        if isinstance(value, float):
            assert math.copysign(1.0, back[key]) == math.copysign(1.0, value)
