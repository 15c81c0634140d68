"""A checkpoint's format is its parts' declarations: none changes without a format bump."""

from __future__ import annotations

import copy
import json
import zipfile
from pathlib import Path

import numpy as np
import pytest

from epuck_swarm import checkpoint, checkpoint_schema
from epuck_swarm.contract import Kind
from epuck_swarm.runspec import RunSpec
from epuck_swarm.state import Field
from epuck_swarm.trial import Trial

SCHEMA = Path(__file__).resolve().parent / "data" / "checkpoint_schema.json"


def test_the_declarations_are_the_committed_schema_of_this_format():
    problem = checkpoint_schema.compare(json.loads(SCHEMA.read_text()), checkpoint_schema.schema())
    assert problem is None, problem


def test_a_changed_declaration_without_a_format_bump_fails(monkeypatch):
    committed = json.loads(SCHEMA.read_text())
    from epuck_swarm.backends.grid import GridBackend

    renamed = tuple(
        Field("h", f.dtype, f.shape, attr=f.attr) if f.name == "heading" else f
        for f in GridBackend.CHECKPOINT_STATE
    )
    monkeypatch.setattr(GridBackend, "CHECKPOINT_STATE", renamed)
    problem = checkpoint_schema.compare(committed, checkpoint_schema.schema())
    assert problem is not None and "(backend grid)" in problem
    assert "Bump checkpoint.FORMAT and regenerate with: python -m" in problem
    monkeypatch.setattr(checkpoint_schema, "FORMAT", checkpoint.FORMAT + 1)
    problem = checkpoint_schema.compare(committed, checkpoint_schema.schema())
    assert problem is not None and "regenerate it with" in problem


def test_a_reordered_state_enum_changes_the_schema():
    committed = json.loads(SCHEMA.read_text())
    now = copy.deepcopy(committed)
    states = now["parts"]["swarm honey_bee"]["states"]
    states[0], states[1] = states[1], states[0]
    assert "swarm honey_bee" in (checkpoint_schema.compare(committed, now) or "")


def test_a_checkpoint_holds_what_its_parts_declare_and_numpy_opens_it(tmp_path):
    spec = RunSpec(algorithm="honey_bee", backend="continuous", size=16, density=0.3, steps=8)
    Trial.build(spec, 4).run(checkpoint_every=4, checkpoints=tmp_path)
    path = tmp_path / "step_4.ckpt"
    header = checkpoint.load(path).header
    with np.load(path, allow_pickle=False) as npz:  # an .npz archive, header.json beside
        names = set(npz.files)
        pose = npz["backend/pose"]
    schema = checkpoint_schema.schema()["parts"]
    for part, described in header["parts"].items():
        key = {"backend": "backend continuous", "swarm": "swarm honey_bee"}.get(part, part)
        fields = [f["name"] for f in described["fields"]]
        assert fields == [s.split(":")[0] for s in schema[key]["fields"]], part
        assert {f"{part}/{f}" for f in fields} <= names
    assert pose.shape == (header["robots"], 3) and pose.dtype == np.float64
    with zipfile.ZipFile(path) as z:
        assert z.namelist()[0] == "header.json"
        assert len(z.namelist()) == 1 + len(checkpoint.members_of(header))


def test_a_declaration_of_an_unknown_dtype_or_a_misplaced_ragged_axis_is_refused():
    with pytest.raises(TypeError, match="dtype 'object' is not one of"):
        Field("x", "object")
    with pytest.raises(TypeError, match="the last of at most two axes"):
        Field("x", "float64", ("ragged", 2))
    with pytest.raises(TypeError, match="an enum field has an integer dtype"):
        Field("x", "float64", enum=Kind)
