"""Checkpoints: a trial stopped at step K and resumed is the same run, bit for bit."""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
import pickle
import re
import shutil
import signal
import subprocess
import sys
import time
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from epuck_swarm import checkpoint, registry, sweep
from epuck_swarm.backends.mechanics import Broadcasts
from epuck_swarm.cli import main
from epuck_swarm.cli.common import clean_json
from epuck_swarm.contract import Action, Kind
from epuck_swarm.errors import ConfigError
from epuck_swarm.recorder import Recorder
from epuck_swarm.results import read_results
from epuck_swarm.runspec import RunSpec
from epuck_swarm.state import GENERATOR, RAGGED, Field
from epuck_swarm.sweep import finished_ids
from epuck_swarm.trial import Trial

K = 15
FAULTS = {"faults": {"destroy_fraction": 0.2, "destroy_step": K + 3}}


def spec(backend: str, algorithm: str, **kw) -> RunSpec:
    base = dict(size=20, density=0.3, steps=2 * K, record_every=5, params=FAULTS)
    return RunSpec(algorithm=algorithm, backend=backend, **{**base, **kw})


class PoseHashes:
    """Records a hash of every robot's pose after every step (not checkpointed)."""

    def __init__(self) -> None:
        self.by_step: dict[int, str] = {}

    def start(self, trial) -> None:
        pass

    def after_step(self, trial) -> None:
        self.by_step[trial.t] = hashlib.sha256(trial.backend.poses().tobytes()).hexdigest()

    def finish(self, trial) -> None:
        pass


def outcome(result) -> str:
    """Everything a result holds but its wall time, NaN-safe."""
    d = dict(result.__dict__)
    d.pop("wall_seconds")
    d["config"] = {k: v for k, v in d["config"].items() if k != "world_meta"}
    return repr(d)


@pytest.mark.parametrize("algorithm", ["naive", "desert_ant", "honey_bee", "threshold_learning"])
@pytest.mark.parametrize("backend", ["grid", "continuous"])
def test_a_resumed_run_is_the_uninterrupted_run(backend, algorithm, tmp_path):
    s = spec(backend, algorithm)
    whole = PoseHashes()
    uninterrupted = Trial.build(s, 7, observers=[whole]).run(
        checkpoint_every=K, checkpoints=tmp_path
    )
    ck = checkpoint.load(tmp_path / f"step_{K}.ckpt")
    assert ck.t == K and ck.header["spec"]["algorithm"] == algorithm
    after = PoseHashes()
    resumed = checkpoint.restore(ck, observers=[after]).run()
    assert sorted(after.by_step) == list(range(K + 1, 2 * K + 1))
    assert all(after.by_step[t] == whole.by_step[t] for t in after.by_step)
    assert outcome(resumed) == outcome(uninterrupted)
    assert resumed.series["E_P"] == uninterrupted.series["E_P"]
    if backend == "grid":  # nothing is rebuilt but caches: the same as never stopping
        plain = PoseHashes()
        never = Trial.build(s, 7, observers=[plain]).run()
        assert plain.by_step == whole.by_step and outcome(never) == outcome(uninterrupted)


class KeepCheckpoints:
    """Copies every checkpoint its trial writes into ``keep`` (a run keeps only two)."""

    def __init__(self, directory: Path, keep: Path) -> None:
        self.directory, self.keep = directory, keep
        keep.mkdir(parents=True, exist_ok=True)

    def start(self, trial) -> None:
        pass

    def after_step(self, trial) -> None:
        for path in self.directory.glob("step_*.ckpt"):
            if not (self.keep / path.name).exists():
                shutil.copy(path, self.keep / path.name)

    def finish(self, trial) -> None:
        self.after_step(trial)


@pytest.mark.parametrize("backend", ["grid", "continuous"])
def test_a_run_resumed_from_any_of_its_checkpoints_is_the_uninterrupted_run(
    backend, tmp_path, capsys
):
    s = spec(backend, "honey_bee", steps=4 * K, params={})
    whole = PoseHashes()
    kept = tmp_path / "kept"
    uninterrupted = Trial.build(
        s, 7, observers=[whole, KeepCheckpoints(tmp_path / "run", kept)]
    ).run(checkpoint_every=K, checkpoints=tmp_path / "run")
    steps = sorted(int(p.stem.removeprefix("step_")) for p in kept.glob("*.ckpt"))
    assert steps == [K, 2 * K, 3 * K]
    for t in steps:
        ck = checkpoint.load(kept / f"step_{t}.ckpt")
        assert ck.every == K  # the cadence it was written at
        after = PoseHashes()
        resumed = checkpoint.restore(ck, observers=[after]).run(
            checkpoint_every=ck.every, checkpoints=tmp_path / f"on{t}"
        )
        assert all(after.by_step[u] == whole.by_step[u] for u in range(t + 1, 4 * K + 1))
        assert outcome(resumed) == outcome(uninterrupted)
    # The command line writes on at the recorded cadence with no checkpoint flag: from the
    # oldest checkpoint, it rebuilds at 2K and 3K as the run did.
    code, err, _ = run_cli(
        ["run", "--resume", str(kept / f"step_{K}.ckpt"), "--checkpoint-every", str(K + 1)],
        capsys,
    )
    assert code == 2 and len(err) == 1 and "--checkpoint-every: " in err[0], err
    assert str(K) in err[0]
    written = (kept / f"step_{3 * K}.ckpt").read_bytes()
    (kept / f"step_{3 * K}.ckpt").unlink()
    code, _, out = run_cli(["run", "--resume", str(kept / f"step_{K}.ckpt"), "--json"], capsys)
    assert code == 0
    (got,) = json.loads(out)["runs"]
    want = clean_json(uninterrupted.final())
    for r in (got, want):  # every final total (pick-ups, stuck shares), not just E_P
        r.pop("wall_seconds")
    assert got == want
    assert (kept / f"step_{3 * K}.ckpt").read_bytes() == written  # written on, the same


def test_a_sweep_resumes_a_run_at_its_checkpoints_cadence(tmp_path):
    s = spec("grid", "naive", steps=4 * K, params={})
    Trial.build(s, 2).run(checkpoint_every=K, checkpoints=tmp_path)
    trial, t, every = sweep._start(s, 2, tmp_path)
    assert (t, every) == (3 * K, K) and trial.t == 3 * K


def test_only_the_last_two_checkpoints_are_kept(tmp_path):
    Trial.build(spec("grid", "naive", steps=50, params={}), 1).run(
        checkpoint_every=10, checkpoints=tmp_path
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["step_30.ckpt", "step_40.ckpt"]


@pytest.fixture(scope="module")
def ckpt(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("ck")
    Trial.build(spec("grid", "honey_bee"), 3).run(checkpoint_every=K, checkpoints=d)
    return d / f"step_{K}.ckpt"


def run_cli(argv, capsys) -> tuple[int, list[str], str]:
    capsys.readouterr()
    code = main(argv)
    out = capsys.readouterr()
    return code, out.err.strip().splitlines(), out.out


def test_the_cli_resumes_to_the_same_result(ckpt, tmp_path, capsys):
    d = tmp_path / "again"
    code, _, whole = run_cli(
        ["run", "--backend", "grid", "--algorithm", "honey_bee", "--size", "20", "--density",
         "0.3", "--steps", str(2 * K), "--record-every", "5", "--seed", "3", "--param",
         "faults.destroy_fraction=0.2", "--param", f"faults.destroy_step={K + 3}",
         "--checkpoint-every", str(K), "--checkpoint", str(d), "--json"],
        capsys,
    )  # fmt: skip
    assert code == 0 and (d / f"step_{K}.ckpt").read_bytes() == ckpt.read_bytes()
    code, _, resumed = run_cli(["run", "--resume", str(ckpt), "--json"], capsys)
    assert code == 0
    a, b = json.loads(whole), json.loads(resumed)
    for r in a["runs"] + b["runs"]:
        r.pop("wall_seconds")
    assert a["runs"] == b["runs"] and json.dumps(a["series"]) == json.dumps(b["series"])


def test_a_branch_changes_only_faults_noise_and_length(ckpt, capsys):
    code, _, out = run_cli(
        ["run", "--from", str(ckpt), "--param", "faults.destroy_fraction=0.5", "--steps",
         str(3 * K), "--json"],
        capsys,
    )  # fmt: skip
    assert code == 0 and json.loads(out)["config"]["steps"] == 3 * K
    for argv, field in (
        (["--param", "honey_bee.t_wait=5"], "honey_bee.t_wait"),
        (["--param", "sensors.comm_radius=3"], "sensors.comm_radius"),
        (["--size", "30"], "--size"),
        (["--steps", str(K)], "--steps"),
    ):
        code, err, _ = run_cli(["run", "--from", str(ckpt), *argv], capsys)
        assert code == 2 and len(err) == 1 and f"{field}: " in err[0], err


@pytest.mark.parametrize(
    ("argv", "field"),
    [
        (["--checkpoint-every", "5"], "--checkpoint-every"),
        (["--checkpoint", "d"], "--checkpoint"),
        (["--checkpoint-every", "0", "--checkpoint", "d"], "--checkpoint-every"),
        (["--checkpoint-every", "5", "--checkpoint", "d", "--runs", "2"], "--checkpoint"),
    ],
)
def test_checkpoint_flags_are_checked(argv, field, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, err, _ = run_cli(
        ["run", "--backend", "grid", "--size", "12", "--steps", "5", *argv], capsys
    )
    assert code == 2 and len(err) == 1 and f"{field}: " in err[0], err


# ------------------------------------------------------------------------- bad checkpoints
def _zip(members: dict[str, bytes]) -> bytes:
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as z:
        for name, data in members.items():
            z.writestr(name, data)
    return out.getvalue()


def _members(path: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(path) as z:
        return {n: z.read(n) for n in z.namelist()}


class Exploit:
    """Unpickling this would run a shell command."""

    def __reduce__(self):
        import os

        return (os.system, (f"touch {Path('/tmp') / 'epuck-swarm-pwned'}",))


def _object_array() -> bytes:
    """An .npy record of an object array: loading it would unpickle."""
    out = io.BytesIO()
    np.lib.format.write_array(out, np.array([Exploit()], dtype=object), allow_pickle=True)
    return out.getvalue()


def _bad_files(ckpt: Path, tmp: Path) -> dict[str, tuple[Path, str]]:
    good = ckpt.read_bytes()
    members = _members(ckpt)
    header = json.loads(members["header.json"])
    old = dict(header, format=2, version="0.0.1")
    pose = "backend/heading.npy"
    tampered = bytearray(members[pose])
    tampered[-1] ^= 0x01
    cases = {
        "missing": (tmp / "none.ckpt", "an existing checkpoint"),
        "truncated": (good[: len(good) // 2], "truncated or corrupt"),
        "empty": (b"", "not a checkpoint at all"),
        "pickle": (pickle.dumps(Exploit()), "not a checkpoint at all"),
        "a scenario": (b'algorithm = "naive"\n', "not a checkpoint at all"),
        "foreign zip": (_zip({"a.txt": b"hello"}), "without a checkpoint's members"),
        "no header kind": (
            _zip({**members, "header.json": json.dumps({"x": 1}).encode()}),
            "is not one",
        ),
        "old format": (
            _zip({**members, "header.json": json.dumps(old).encode()}),
            "written in checkpoint format 2 (by epuck-swarm 0.0.1); this version (",
        ),
        "tampered state": (_zip({**members, pose: bytes(tampered)}), "checksum"),
        "a member missing": (
            _zip({k: v for k, v in members.items() if k != pose}),
            "lacks arrays its header declares",
        ),
        "an object array": (_zip({**members, pose: _object_array()}), "checksum"),
    }
    out = {}
    for name, (data, why) in cases.items():
        if isinstance(data, Path):
            out[name] = (data, why)
            continue
        path = tmp / f"{name.replace(' ', '_')}.ckpt"
        path.write_bytes(data)
        out[name] = (path, why)
    return out


def test_bad_checkpoints_are_one_line_errors_and_run_no_code(ckpt, tmp_path, capsys):
    marker = Path("/tmp") / "epuck-swarm-pwned"
    marker.unlink(missing_ok=True)
    for name, (path, why) in _bad_files(ckpt, tmp_path).items():
        code, err, _ = run_cli(["run", "--resume", str(path)], capsys)
        assert code == 2 and len(err) == 1 and "Traceback" not in err[0], (name, err)
        assert err[0].startswith("epuck-swarm: error: --resume: ") and why in err[0], (name, err)
    assert not marker.exists()


#: A real checkpoint of format 3 (header.json, state.json, arrays.npy), written by the
#: version before checkpoints by declaration: `run --algorithm naive --backend grid --size 12
#: --density 0.3 --steps 10 --seed 3 --checkpoint-every 5 --checkpoint DIR`.
FORMAT_3 = Path(__file__).resolve().parent / "data" / "checkpoint_format3.ckpt"


@pytest.mark.parametrize("flag", ["--resume", "--from"])
def test_an_older_format_is_a_one_line_error_naming_its_format(flag, tmp_path, capsys):
    with zipfile.ZipFile(FORMAT_3) as z:
        assert json.loads(z.read("header.json"))["format"] == 3
    code, err, out = run_cli(["run", flag, str(FORMAT_3)], capsys)
    assert code == 2 and len(err) == 1 and not out, err
    assert err[0].startswith(f"epuck-swarm: error: {flag}: ")
    assert "was written in checkpoint format 3 (by epuck-swarm 0.1.0)" in err[0]
    assert f"reads format {checkpoint.FORMAT} only" in err[0]
    design = tmp_path / "from_old.toml"
    design.write_text(f'from = "{FORMAT_3}"\nruns = 1\nsteps = 20\n')
    code, err, _ = run_cli(["sweep", str(design), "--out", str(tmp_path / "out")], capsys)
    assert code == 2 and len(err) == 1 and "checkpoint format 3" in err[0], err


def _forged(ckpt: Path, header_edit=None, member_edits=None) -> bytes:
    """``ckpt`` changed, with its checksum made good again."""
    members = _members(ckpt)
    header = json.loads(members.pop("header.json"))
    if header_edit is not None:
        header_edit(header)
    members.update(member_edits or {})
    order = checkpoint.members_of(header)
    header["sha256"] = checkpoint._digest(header, [members[n] for n in order])
    return _zip({"header.json": json.dumps(header).encode(), **{n: members[n] for n in order}})


def test_a_forged_checkpoint_is_refused_even_with_a_good_checksum(ckpt):
    """A checkpoint names classes only to compare them; it cannot smuggle in code or fields."""

    def foreign_class(header):
        header["parts"]["backend"]["class"] = "os:system"

    ck = checkpoint.parse(_forged(ckpt, foreign_class), Path("forged.ckpt"))
    with pytest.raises(ConfigError, match="holds its backend as a os:system, where the trial"):
        checkpoint.restore(ck)

    def renamed_field(header):
        header["parts"]["swarm"]["fields"][0]["name"] = "mood"

    members = _members(ckpt)
    mood = {"swarm/mood.npy": members["swarm/state.npy"]}
    ck = checkpoint.parse(_forged(ckpt, renamed_field, mood), Path("forged.ckpt"))
    with pytest.raises(ConfigError, match="declares its swarm otherwise than this version"):
        checkpoint.restore(ck)

    objects = {"backend/heading.npy": _object_array()}
    with pytest.raises(
        ConfigError, match="forged.ckpt' is not allowed.*a dtype or layout no field"
    ):
        checkpoint.parse(_forged(ckpt, member_edits=objects), Path("forged.ckpt"))


@settings(
    max_examples=40,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(data=st.data())
def test_fuzzed_checkpoints_fail_cleanly_or_resume_the_same_run(ckpt, data):
    good = ckpt.read_bytes()
    cut = data.draw(st.integers(0, len(good)), label="keep")
    flips = data.draw(st.lists(st.integers(0, max(cut - 1, 0)), max_size=3), label="flips")
    blob = bytearray(good[:cut])
    for i in flips:
        if blob:
            blob[i] ^= 0xFF
    try:
        ck = checkpoint.parse(bytes(blob), Path("fuzzed.ckpt"))
    except ConfigError as e:
        assert str(e).startswith("--resume: 'fuzzed.ckpt' is not allowed")
        return
    # A change that leaves a readable checkpoint (zip metadata) must leave the same run.
    original = checkpoint.load(ckpt)
    assert ck.header == original.header and _same_parts(ck, original)


def _same_array(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def _same_parts(a, b) -> bool:
    return a.parts.keys() == b.parts.keys() and all(
        a.parts[p].keys() == b.parts[p].keys()
        and all(_same_array(a.parts[p][f][k], b.parts[p][f][k]) for k in a.parts[p][f])
        for p in a.parts
        for f in a.parts[p]
    )


# ------------------------------------------------------------------------------ sweeps
DESIGN = """runs = 1
steps = 5000
record_every = 500
seed = 5
[factors]
algorithm = ["naive"]
backend = ["grid"]
size = [100]
density = [0.5]
swarm_density = [0.5]
"""


def _sweep(design: Path, out: Path) -> list[str]:
    return [
        sys.executable, "-m", "epuck_swarm", "sweep", str(design), "--out", str(out),
        "--workers", "1", "--quiet", "--checkpoint-every", "500",
    ]  # fmt: skip


def _comparable(rows: pd.DataFrame) -> pd.DataFrame:
    drop = [c for c in rows.columns if "seconds" in c or c in ("worker", "resumed_from")]
    return rows.drop(columns=drop).sort_index(axis=1)


@pytest.mark.slow
def test_a_sigkilled_sweep_resumes_its_run_from_the_checkpoint(tmp_path):
    design = tmp_path / "d.toml"
    design.write_text(DESIGN)
    out = tmp_path / "killed"
    proc = subprocess.Popen(_sweep(design, out), start_new_session=True)
    checkpoints = out / "checkpoints"
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None:
        if any(checkpoint._step_of(p) >= 1000 for p in checkpoints.glob("*/step_*.ckpt")):
            break
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not finished_ids(out), "the run finished before the kill"
    last = max(checkpoint._step_of(p) for p in checkpoints.glob("*/step_*.ckpt"))
    assert 1000 <= last < 5000
    subprocess.run(_sweep(design, out), check=True)
    resumed = read_results(out)
    assert resumed["resumed_from"].tolist() == [last]  # started from the checkpoint, not 0
    assert not any(checkpoints.glob("*/step_*.ckpt"))  # a finished run's are deleted
    whole = tmp_path / "whole"
    subprocess.run(_sweep(design, whole), check=True)
    uninterrupted = read_results(whole)
    assert uninterrupted["resumed_from"].tolist() == [0]
    pd.testing.assert_frame_equal(_comparable(resumed), _comparable(uninterrupted))


# ------------------------------------------------------------------ designs from checkpoints
@pytest.fixture(scope="module")
def two_states(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("states")
    for seed in (1, 2):
        Trial.build(spec("grid", "naive", steps=60, params={}), seed).run(
            checkpoint_every=40, checkpoints=d / f"s{seed}"
        )
    return d


def _branch_design(root: Path, extra: str = "", factors: str = "") -> Path:
    path = root / "branch.toml"
    path.write_text(
        'from = ["s1/step_40.ckpt", "s2/step_40.ckpt"]\nruns = 1\nsteps = 120\n'
        + extra
        + '[factors]\n"param.faults.destroy_fraction" = [0.0, 0.5]\n'
        '"param.faults.destroy_step" = [50]\n' + factors
    )
    return path


def test_a_design_from_checkpoints_pairs_fault_levels_in_the_report(two_states, capsys):
    design = _branch_design(two_states)
    out, report = two_states / "sweep", two_states / "report"
    assert main(["sweep", str(design), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    rows = read_results(out)
    assert len(rows) == 4 and set(rows["factor.from"].map(lambda p: Path(p).parent.name)) == {
        "s1",
        "s2",
    }
    assert (rows["cfg.steps"] == 120).all()  # the design's length, not the checkpoint's 60
    assert main(["report", str(out), "--out", str(report)]) == 0
    text = (report / "report.md").read_text()
    assert "## Branches from checkpoints" in text and "s1/step_40.ckpt" in text
    table = pd.read_csv(report / "branches_destroy_fraction.csv")
    assert list(table["checkpoint"][:2]) == ["s1/step_40.ckpt", "s2/step_40.ckpt"]
    # destroying half the swarm never delivers more on the same state
    assert (table["0.5"][:2] <= table["0.0"][:2]).all()


@pytest.mark.parametrize(
    ("extra", "factors", "field"),
    [
        ("", 'algorithm = ["honey_bee"]\n', "factors.algorithm"),
        ("", '"param.naive.t_load" = [3]\n', "factors.param.naive.t_load"),
    ],
)
def test_a_design_from_checkpoints_refuses_other_factors(two_states, extra, factors, field):
    from epuck_swarm.design import load_design

    with pytest.raises(ConfigError, match=rf"branch.toml: {re.escape(field)}: "):
        load_design(_branch_design(two_states, extra, factors))


def test_a_design_from_checkpoints_checks_runs_steps_and_files(two_states):
    from epuck_swarm.design import parse_design

    base = {"from": str(two_states / "s1" / "step_40.ckpt"), "runs": 1, "steps": 120}
    with pytest.raises(ConfigError, match="d: runs: 2 .*1 with from"):
        parse_design({**base, "runs": 2}, "d")
    with pytest.raises(ConfigError, match="d: steps: 30 .*more than step_40.ckpt's 40"):
        parse_design({**base, "steps": 30}, "d")
    with pytest.raises(ConfigError, match="d: from: .*an existing checkpoint"):
        parse_design({**base, "from": "nowhere.ckpt"}, "d")


def test_peek_checks_the_whole_file_but_decodes_only_the_header(ckpt, tmp_path):
    whole, head = checkpoint.load(ckpt), checkpoint.peek(ckpt)
    assert head.header == whole.header and head.parts == {} and head.t == whole.t
    broken = tmp_path / "broken.ckpt"
    data = bytearray(ckpt.read_bytes())
    data[len(data) // 2] ^= 0xFF  # in the state or the arrays, not the header
    broken.write_bytes(bytes(data))
    with pytest.raises(ConfigError, match="corrupt"):
        checkpoint.peek(broken)


# ------------------------------------------------------------- a user's controller's state
@dataclass(frozen=True)
class WandererParams:
    """A wanderer's only parameter: how often it turns (steps)."""

    turn_every: int = 4


class Wanderer:
    """A user's controller: turns to a random heading every few steps, counts its turns.

    Its future depends on its step count, its heading, its turns and its generator: what
    it declares.
    """

    state = "wander"
    role = "wanderer"
    CHECKPOINT_STATE = (
        ("steps", "int64"),  # a plain (name, dtype[, shape]) tuple is a Field
        ("heading", "float64"),
        Field("turns", "int64", (RAGGED,)),
        Field("rng", GENERATOR),
        Field("item_type", "int64", enum=Kind),
    )

    def __init__(self, params: WandererParams, rng: np.random.Generator, item_type: Kind):
        self.params, self.rng, self.item_type = params, rng, item_type
        self.steps, self.heading = 0, 0.0
        self.turns: list[int] = []

    def act(self, p):
        self.steps += 1
        if self.steps % self.params.turn_every == 0:
            self.heading = float(self.rng.uniform(-math.pi, math.pi))
            self.turns.append(self.steps)
        return Action(heading=self.heading - p.heading, avoid=True)


class Undeclared:
    """A user's controller that declares nothing."""

    state = "wander"
    role = "wanderer"
    act = Wanderer.act
    __init__ = Wanderer.__init__


class Unsaveable(Wanderer):
    """Says it cannot be checkpointed."""

    CHECKPOINT_STATE = None


def _register(monkeypatch, name: str, cls: type) -> None:
    def build(params, kinds, rngs):
        return [cls(params, rng, k) for k, rng in zip(kinds, rngs, strict=True)]

    spec = registry.ControllerSpec(
        name, WandererParams, build, states=("wander",), roles=("wanderer",)
    )
    monkeypatch.setitem(registry._REGISTRY, name, spec)


@pytest.mark.parametrize("backend", ["grid", "continuous"])
def test_a_users_declared_controller_resumes_bit_for_bit(backend, tmp_path, monkeypatch):
    _register(monkeypatch, "wanderer", Wanderer)
    s = spec(backend, "wanderer")
    whole = PoseHashes()
    uninterrupted = Trial.build(s, 5, observers=[whole]).run(
        checkpoint_every=K, checkpoints=tmp_path
    )
    ck = checkpoint.load(tmp_path / f"step_{K}.ckpt")
    assert ck.header["path"] == "per_robot"
    turns = ck.parts["controllers"]["turns"]
    assert turns["#lengths"].sum() > 0 and turns[""].dtype == np.int64  # ragged, declared
    after = PoseHashes()
    resumed = checkpoint.restore(ck, observers=[after]).run()
    assert all(after.by_step[t] == whole.by_step[t] for t in after.by_step)
    assert outcome(resumed) == outcome(uninterrupted)


def test_a_controller_without_a_declaration_is_refused_before_its_first_step(
    monkeypatch, tmp_path, capsys
):
    class Counting(Undeclared):
        acted = 0

        def act(self, p):
            Counting.acted += 1
            return super().act(p)

    _register(monkeypatch, "undeclared", Counting)
    argv = ["run", "--algorithm", "undeclared", "--backend", "grid", "--size", "12",
            "--steps", "20", "--quiet", "--checkpoint-every", "5", "--checkpoint",
            str(tmp_path / "ck")]  # fmt: skip
    code, err, _ = run_cli(argv, capsys)
    assert code == 2 and len(err) == 1 and Counting.acted == 0, err
    assert "--checkpoint-every: " in err[0] and "Counting" in err[0]
    assert "declares CHECKPOINT_STATE" in err[0] and "docs/checkpoints.md" in err[0]
    _register(monkeypatch, "unsaveable", Unsaveable)
    argv[2] = "unsaveable"
    code, err, _ = run_cli(argv, capsys)
    assert code == 2 and len(err) == 1 and "CHECKPOINT_STATE = None" in err[0], err
    assert main(argv[:10]) == 0  # without checkpoints it runs


def test_a_declaration_that_does_not_match_the_state_is_a_bug_named_on_save(monkeypatch, tmp_path):
    class Lying(Wanderer):
        CHECKPOINT_STATE = (("steps", "int64"), ("heading", "float64", (2,)))

    _register(monkeypatch, "lying", Lying)
    with pytest.raises(TypeError, match=r"Lying holds controllers.heading of shape \(\d+,\)"):
        Trial.build(spec("grid", "lying"), 1).run(checkpoint_every=K, checkpoints=tmp_path)


@pytest.mark.parametrize("per_robot", [False, True])
def test_broadcasts_in_flight_are_saved_as_the_path_holds_them(per_robot, tmp_path):
    """A dance sent in the step before a checkpoint is heard in the step after it."""
    from epuck_swarm.controllers.honey_bee import Dance

    trial = Trial.build(spec("grid", "honey_bee", params={}), 3, per_robot=per_robot)
    trial.observers.insert(0, Recorder(5))
    trial.start()
    dances = (Dance((1.5, -2.0), 0.75, Kind.P), Dance((0.0, 3.25), 1.0, Kind.NP))
    layout = checkpoint._message(trial)
    payloads = tuple(dances) if per_robot else np.array([layout.row(d) for d in dances])
    trial.backend.outbox = Broadcasts(
        np.array([1, 4]), np.array([2.5, 3.5]), np.array([0.5, 7.5]), payloads
    )
    ck = checkpoint.parse(checkpoint.capture(trial), tmp_path / "x.ckpt")
    sent = checkpoint.rebuild(trial.plan, ck).backend.outbox
    assert sent.senders.tolist() == [1, 4] and sent.x.tolist() == [2.5, 3.5]
    assert sent.y.tolist() == [0.5, 7.5]
    if per_robot:
        assert sent.payloads == dances and all(type(d.kind) is Kind for d in sent.payloads)
    else:
        assert np.array_equal(sent.payloads, payloads)
