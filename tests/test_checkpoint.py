"""Checkpoints: a trial stopped at step K and resumed is the same run, bit for bit."""

from __future__ import annotations

import hashlib
import io
import json
import os
import pickle
import re
import shutil
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from epuck_swarm import checkpoint, sweep
from epuck_swarm.cli import main
from epuck_swarm.cli.common import clean_json
from epuck_swarm.errors import ConfigError
from epuck_swarm.results import read_results
from epuck_swarm.runspec import RunSpec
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


def _bad_files(ckpt: Path, tmp: Path) -> dict[str, tuple[Path, str]]:
    good = ckpt.read_bytes()
    members = _members(ckpt)
    header = json.loads(members["header.json"])
    old = dict(header, version="0.0.1")
    foreign_type = json.loads(members["state.json"])
    foreign_type["backend"]["o"] = "os:system"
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
        "old version": (
            _zip({**members, "header.json": json.dumps(old).encode()}),
            "version 0.0.1",
        ),
        "tampered state": (
            _zip({**members, "state.json": json.dumps(foreign_type).encode()}),
            "checksum",
        ),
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


def test_a_checkpoint_naming_a_foreign_type_is_refused_even_with_a_good_checksum(ckpt):
    members = _members(ckpt)
    state = json.loads(members["state.json"])
    state["backend"]["o"] = "os:system"
    body = json.dumps(state).encode()
    header = json.loads(members["header.json"])
    header["sha256"] = checkpoint._digest(header, body, members["arrays.npy"])
    data = _zip({"header.json": json.dumps(header).encode(), "state.json": body,
                 "arrays.npy": members["arrays.npy"]})  # fmt: skip
    ck = checkpoint.parse(data, Path("forged.ckpt"))
    with pytest.raises(ConfigError, match="not an epuck-swarm type"):
        checkpoint.restore(ck)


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
    assert ck.header == original.header and ck.state == original.state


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
    assert head.header == whole.header and head.state == {} and head.t == whole.t
    broken = tmp_path / "broken.ckpt"
    data = bytearray(ckpt.read_bytes())
    data[len(data) // 2] ^= 0xFF  # in the state or the arrays, not the header
    broken.write_bytes(bytes(data))
    with pytest.raises(ConfigError, match="corrupt"):
        checkpoint.peek(broken)
