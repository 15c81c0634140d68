"""``epuck-swarm tune`` end to end on tiny real studies: it improves on a bad start, its
best.toml reproduces the best trial, a killed tuner resumes without repeating finished work,
and bad studies fail on one line before any run."""

import contextlib
import io
import json
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import pandas as pd
import pytest

from epuck_swarm.cli import main
from epuck_swarm.lock import hold
from epuck_swarm.results import read_results
from epuck_swarm.sweep import finished_ids
from epuck_swarm.tuning.objective import parse_objective
from epuck_swarm.tuning.runner import DB, STUDY_NAME
from epuck_swarm.tuning.study import load_study
from tests.helpers import require

optuna = require("optuna")  # the tune extra; without it this module is skipped (or fails in CI)

REPO = Path(__file__).resolve().parents[1]

# A deliberately bad start: tau(0) = 0.05 gives no robot of six a P item type (E_P = 0), and
# one-step walk legs keep the swarm near the nest. Both are tuned.
BAD_START = """\
description = "tiny naive study with a bad start"
algorithm = "naive"
backend = "grid"
size = 12
density = 0.3
ratio = 0.5
tau = 0.05
steps = {steps}
record_every = 20
seeds = [1, 2]
objective = "{objective}"
trials = 6
startup_trials = 3
seed = 5
[params.naive]
walk_max_length = 1
[search]
"param.naive.walk_max_length" = {{ type = "int", low = 1, high = 20 }}
tau = {{ type = "float", low = 0.0, high = 1.0 }}
"""


def write_study(
    tmp_path: Path,
    name: str = "study.toml",
    steps: int = 100,
    objective: str = "E_P",
    **replace: str,
) -> Path:
    text = BAD_START.format(steps=steps, objective=objective)
    for old, new in replace.items():
        text = text.replace(old, new)
    path = tmp_path / name
    path.write_text(text)
    return path


def tune_json(capsys, *args: str) -> dict:
    assert main(["tune", *args, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """One tiny study, tuned once (uninterrupted) for the tests that read it."""
    root = tmp_path_factory.mktemp("tune")
    study = write_study(root)
    out = root / "out"
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        assert main(["tune", str(study), "--out", str(out), "--workers", "1", "--json"]) == 0
    return study, out, json.loads(buffer.getvalue())


@pytest.mark.slow
def test_a_tiny_study_beats_a_bad_start(tiny):
    _, out, result = tiny
    for key in ("best_value", "best_params", "trials", "default_value"):
        assert key in result
    assert result["default_value"] == 0.0  # no P forager at tau(0) = 0.05
    first = result["trials"][0]
    assert first["start"] == "defaults" and first["value"] == result["default_value"]
    assert first["params"] == {"param.naive.walk_max_length": 1, "tau": 0.05}
    assert len(result["trials"]) == result["complete"] == 6
    assert result["best_value"] > result["default_value"] + 0.2
    assert result["best_params"]["tau"] > 0.2
    assert max(t["value"] for t in result["trials"]) == result["best_value"]
    trials = pd.read_parquet(out / "trials.parquet")
    assert len(trials) == 6 and (trials["state"] == "COMPLETE").all()
    assert trials["values"].map(len).eq(2).all()  # one value per tuning seed
    assert (out / "history.png").stat().st_size > 0
    assert (out / "importances.png").stat().st_size > 0


@pytest.mark.slow
def test_best_toml_loads_back_to_the_tuned_values(tiny):
    _, out, result = tiny
    text = (out / "best.toml").read_text(encoding="utf-8")
    assert text.startswith("# Written by epuck-swarm tune from ")
    data = tomllib.loads(text)
    assert data["tau"] == result["best_params"]["tau"]  # every bit of the float
    walk = data["params"]["naive"]["walk_max_length"]
    assert walk == result["best_params"]["param.naive.walk_max_length"]
    assert (data["seed"], data["runs"], data["description"][:5]) == (1, 2, "Tuned")


@pytest.mark.slow
def test_best_toml_runs_and_reproduces_the_best_trial(tiny, capsys):
    _, out, result = tiny
    assert main(["run", str(out / "best.toml"), "--json"]) == 0
    run = json.loads(capsys.readouterr().out)
    assert run["seeds"] == [1, 2]  # the tuning seeds, as the file's seed and runs say
    assert run["E_P"] == pytest.approx(result["best_value"], abs=1e-12)
    assert (
        run["config"]["naive"]["walk_max_length"]
        == result["best_params"]["param.naive.walk_max_length"]
    )
    assert main(["run", str(out / "defaults.toml"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["E_P"] == result["default_value"]


@pytest.mark.slow
def test_a_rerun_continues_and_a_different_study_is_refused(tiny, tmp_path, capsys):
    study, out, result = tiny
    again = tune_json(capsys, str(study), "--out", str(out), "--workers", "1")
    assert again["executed_runs"] == 0 and again["trials"] == result["trials"]
    other = write_study(tmp_path, **{"seeds = [1, 2]": "seeds = [1, 3]"})
    before = finished_ids(out)
    assert main(["tune", str(other), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--out" in err and "other defaults, seeds" in err
    assert finished_ids(out) == before


@pytest.mark.slow
def test_a_second_tuner_on_the_same_directory_is_refused(tiny, capsys):
    study, out, _ = tiny
    with hold(out, "tune"):
        assert main(["tune", str(study), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no other epuck-swarm process writes to" in err
    assert f"tune (pid {os.getpid()} on " in err


def _complete(out: Path) -> list:
    study = optuna.load_study(study_name=STUDY_NAME, storage=f"sqlite:///{out / DB}")
    return [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]


def _complete_in_table(trials) -> int:
    """COMPLETE rows of the tuner's table, read through one file handle.

    The tuner replaces the file atomically, but a reader that opens the path twice (pyarrow
    reads the footer and the pages apart) can straddle a replacement; one handle holds one
    version of the file.
    """
    if not trials.is_file():
        return 0
    with open(trials, "rb") as f:
        return int((pd.read_parquet(f)["state"] == "COMPLETE").sum())


@pytest.mark.slow
def test_a_killed_tuner_resumes_without_repeating_finished_trials(tiny, tmp_path, capsys):
    study, _, whole = tiny
    out = tmp_path / "killed"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "epuck_swarm",
            "tune",
            str(study),
            "--out",
            str(out),
            "--workers",
            "1",
            "--quiet",
        ],
        cwd=REPO,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    deadline = time.monotonic() + 90
    try:
        while time.monotonic() < deadline:
            if _complete_in_table(out / "trials.parquet") >= 2:
                break
            assert proc.poll() is None, proc.stderr.read().decode()
            time.sleep(0.02)
        else:
            pytest.fail("the tuner finished no 2 trials in 90 s")
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    before = {t.number: (t.params, t.value) for t in _complete(out)}
    assert 2 <= len(before) < 6, "killed too late to test resuming"
    parts = {p: p.stat().st_mtime_ns for p in (out / "results").rglob("*.parquet")}
    ids = finished_ids(out)  # the batches and the killed tuner's journal
    result = tune_json(capsys, str(study), "--out", str(out), "--workers", "1")
    assert result["complete"] == 6
    after = {t.number: (t.params, t.value) for t in _complete(out)}
    assert {k: after[k] for k in before} == before  # finished trials kept as they were
    assert {p: p.stat().st_mtime_ns for p in parts} == parts  # no finished run rewritten
    assert result["executed_runs"] == len(finished_ids(out) - ids)  # each missing run once
    assert read_results(out)["run_id"].is_unique  # and none twice
    assert result["executed_runs"] <= 2 * (6 - len(before))
    # The resumed study is the same sequence of trials as the uninterrupted one.
    assert [(t["params"], t["value"]) for t in result["trials"]] == [
        (t["params"], t["value"]) for t in whole["trials"]
    ]


@pytest.mark.slow
def test_a_tuner_killed_while_storing_a_trial_resumes_the_same_sequence(tiny, tmp_path, capsys):
    """Optuna stores an asked trial's values one at a time: a kill can leave some unstored."""
    study, _, whole = tiny
    out = tmp_path / "partial"
    tune_json(capsys, str(study), "--out", str(out), "--workers", "1", "--trials", "2")
    ostudy = optuna.load_study(study_name=STUDY_NAME, storage=f"sqlite:///{out / DB}")
    ostudy.ask().suggest_int("param.naive.walk_max_length", 1, 20)  # tau never stored
    result = tune_json(capsys, str(study), "--out", str(out), "--workers", "1")
    assert result["complete"] == 6
    assert any("before all their values were stored" in n for n in result["notes"])
    assert [(t["params"], t["value"]) for t in result["trials"]] == [
        (t["params"], t["value"]) for t in whole["trials"]
    ]
    # A trial fixed in advance (enqueued) keeps all its values, stored or not.
    fixed = {"param.naive.walk_max_length": 7, "tau": 0.6}
    ostudy.enqueue_trial(fixed)
    ostudy.ask().suggest_int("param.naive.walk_max_length", 1, 20)
    again = tune_json(capsys, str(study), "--out", str(out), "--workers", "1", "--trials", "7")
    assert again["trials"][-1]["params"] == fixed


WALK = '"param.naive.walk_max_length" = { type = "int", low = 1, high = 20 }'
TAU = 'tau = { type = "float", low = 0.0, high = 1.0 }'

BAD = [
    (
        {WALK: '"param.naive.nope" = { type = "int", low = 1, high = 20 }'},
        "search: 'param.naive.nope'",
    ),
    (
        {TAU: '"param.navigation.fov" = { type = "float", low = 1.0, high = 2.0 }'},
        "search: 'param.navigation.fov'",
    ),
    (
        {
            TAU:  # WalkParams: every algorithm's
            '"param.naive.walk_wall_clarity" = { type = "float", low = 0.2, high = 1.5 }'
        },
        "search.param.naive.walk_wall_clarity.high",
    ),
    (
        {WALK: '"param.honey_bee.t_wait" = { type = "int", low = 1, high = 20 }'},
        "search.param.honey_bee",
    ),
    ({"low = 1, high = 20": "low = 20, high = 1"}, "search.param.naive.walk_max_length"),
    ({"low = 1, high = 20": "low = 0, high = 20"}, "search.param.naive.walk_max_length.low"),
    (
        {TAU: 'tau = { type = "float", low = 0.5, high = 1.5 }'},
        "search.tau.high",
    ),
    (
        {TAU: 'tau = { type = "categorical", choices = [] }'},
        "search.tau.choices",
    ),
    (
        {TAU: 'tau = { type = "log", low = 0.0, high = 1.0 }'},
        "search.tau.low",
    ),
    (
        {TAU: 'swarm_density = { type = "float", low = 0.1, high = 1.0 }'},
        "search.swarm_density",
    ),
    ({'objective = "E_P"': 'objective = "E_P@30"'}, "objective"),
    ({'objective = "E_P"': 'objective = "E_X"'}, "objective"),
    (
        {
            TAU:  # 4 is even: inside the range
            '"param.navigation.candidates" = { type = "int", low = 3, high = 9 }'
        },
        "search.param.navigation.candidates.value: 4",
    ),
    ({"seeds = [1, 2]": "seeds = []"}, "seeds"),
    ({"seeds = [1, 2]": "seeds = [1, 1]"}, "seeds"),
    ({"trials = 6": 'trials = 6\nsampler = "grid"'}, "sampler"),
    ({"trials = 6": "trials = 6\nbogus = 1"}, "bogus"),
    ({"density = 0.3": "density = 1.3"}, "density"),
    (
        {"walk_max_length = 1\n": "walk_max_length = -1\n"},
        "study.toml: [params.naive] walk_max_length",
    ),
]


@pytest.mark.parametrize(("replace", "field"), BAD)
def test_bad_study_is_one_line_and_exit_2_before_any_run(replace, field, tmp_path, capsys):
    study = write_study(tmp_path, **replace)
    out = tmp_path / "out"
    assert main(["tune", str(study), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and field in err and "Traceback" not in err
    assert not out.exists()  # nothing ran, nothing was created


def test_a_study_example_parses_and_its_defaults_are_the_first_trial(tmp_path):
    path = tmp_path / "example.toml"
    path.write_text("""\
description = "naive on a small uniform world"
algorithm = "naive"          # any run key: backend, distribution, size, density, ratio,
backend = "grid"             # tau, swarm_density, steps, or world / scenario = "FILE"
size = 30
density = 0.2
steps = 500
seeds = [1, 2, 3]            # every trial is scored on these
objective = "E_P"            # or "E_P+0.5*E_NP", or "E_P@400"
trials = 20                  # default for --trials
[search]
"param.naive.walk_max_length" = { type = "int", low = 2, high = 30 }
tau = { type = "float", low = 0.0, high = 1.0 }
""")
    study = load_study(path)
    assert study.trials == 20 and study.seeds == (1, 2, 3) and study.sampler == "tpe"
    assert study.start() == {"param.naive.walk_max_length": 10, "tau": 0.5}
    # The defaults and a trial that lands on them are one configuration, so one set of runs.
    assert [r.run_id for r in study.runs()] == [
        r.run_id for r in study.runs({"param.naive.walk_max_length": 10, "tau": 0.5})
    ]
    assert len({r.seed for r in study.runs({"tau": 0.9})}) == 3


def test_a_scenario_based_study_takes_the_scenario_and_overrides_it(tmp_path):
    path = tmp_path / "b.toml"
    path.write_text(
        f'scenario = "{REPO / "worlds" / "scenario_b.toml"}"\nalgorithm = "naive"\n'
        "steps = 3000\nseeds = [1]\n[search]\n"
        '"param.naive.walk_max_length" = { type = "int", low = 2, high = 30 }\n'
    )
    spec = load_study(path).spec()
    assert (spec.distribution, spec.size, spec.density, spec.ratio, spec.tau) == (
        "gaussian",
        100,
        0.9,
        0.2,
        0.8,
    )
    assert (spec.algorithm, spec.steps, spec.backend) == ("naive", 3000, "grid")


def test_objectives_read_final_values_weighted_sums_and_recorded_steps():
    row = {
        "E_P": 0.6,
        "E_NP": 0.2,
        "series.t": [0, 200, 400, 500],
        "series.E_P": [0.0, 0.1, 0.3, 0.6],
        "series.E_NP": [0.0, 0.05, 0.1, 0.2],
    }
    assert parse_objective("E_P").value(row) == 0.6
    assert parse_objective("E_P+0.5*E_NP").value(row) == pytest.approx(0.7)
    assert parse_objective(" E_P - 2*E_NP@400 ").value(row) == pytest.approx(0.4)
    assert parse_objective("E_P@400").value(row) == 0.3
    assert parse_objective("E_P+0.5*E_NP").text() == "E_P+0.5*E_NP"
    parse_objective("E_P@500").check_steps(500, 200, "objective")  # the last step is recorded
    with pytest.raises(ValueError, match="a recorded step"):
        parse_objective("E_P@300").check_steps(500, 200, "objective")
    row["series.tau"] = [0.8, 0.1, 0.5, 0.7]
    row["tau"] = 0.05  # a design's factor tau(0), not the final task allocation
    assert parse_objective("tau@400-tau@200").value(row) == pytest.approx(0.4)
    assert parse_objective("tau").value(row) == 0.7  # the last sample: the last step's
    for bad in ("", "E_P E_NP", "E_P+", "2*", "TAU", "tau_P"):
        with pytest.raises(ValueError, match="METRIC"):
            parse_objective(bad)


@pytest.mark.slow
def test_defaults_outside_the_space_are_scored_but_not_a_trial(tmp_path, capsys):
    study = write_study(
        tmp_path,
        objective="E_P+0.5*E_NP@40",
        steps=40,
        **{"trials = 6": "trials = 2", "low = 1, high = 20": "low = 5, high = 20"},
    )
    result = tune_json(capsys, str(study), "--out", str(tmp_path / "out"), "--workers", "1")
    assert len(result["trials"]) == 2 and all("start" not in t for t in result["trials"])
    assert result["default_value"] is not None
    assert any("outside the search space" in n for n in result["notes"])
    assert result["executed_runs"] == 3 * 2  # the defaults and two trials, two seeds each


@pytest.mark.slow
def test_cmaes_is_selectable_and_differs_from_random_search(tmp_path, capsys):
    sequences = {}
    for sampler in ("cmaes", "random"):
        study = write_study(
            tmp_path,
            name=f"{sampler}.toml",
            steps=40,
            **{
                "trials = 6": f'trials = 4\nsampler = "{sampler}"',
                "startup_trials = 3": "startup_trials = 2",
            },
        )
        result = tune_json(capsys, str(study), "--out", str(tmp_path / sampler), "--workers", "1")
        assert result["sampler"] == sampler and result["complete"] == 4
        sequences[sampler] = [t["params"] for t in result["trials"]]
    assert sequences["cmaes"][:2] == sequences["random"][:2]  # defaults, one random start
    assert sequences["cmaes"][2:] != sequences["random"][2:]  # then CMA-ES proposes


@pytest.mark.slow
def test_fresh_seed_comparison_of_a_study_directory(tiny, capsys):
    from epuck_swarm.analysis.tuned import load_study_dir, rank_test
    from epuck_swarm.analysis.tuned import main as tuned_main

    _, out, result = tiny
    for arm in ("best", "defaults"):
        assert (
            main(
                [
                    "run",
                    str(out / f"{arm}.toml"),
                    "--seed",
                    "1000",
                    "--runs",
                    "4",
                    "--out",
                    str(out / f"fresh_{arm}.parquet"),
                    "--quiet",
                ]
            )
            == 0
        )
    record = load_study_dir(out)
    assert record["fresh_seeds"] == [1000, 1001, 1002, 1003]
    assert record["tuning_best"] == result["best_value"]
    assert record["tuning_default"] == result["default_value"]
    assert (record["default"] == 0).all()  # tau(0) = 0.05: no P forager on any seed
    assert (record["tuned"] > 0).all()
    test = rank_test(record["tuned"], record["default"])
    assert test["A12"] == 1.0 and test["p"] < 0.05  # 4 vs 4, all above: p = 2/70
    assert tuned_main([str(out.parent)]) == 0
    table = capsys.readouterr().out
    assert "| uniform Λ=12" in table and "naive" in table
    assert rank_test([0.1, 0.2], [0.2, 0.1]) == {"U": 2.0, "p": 1.0, "A12": 0.5}


@pytest.mark.slow
def test_every_shipped_study_loads_with_its_objective_on_recorded_steps():
    studies = sorted((REPO / "designs" / "tuning").glob("*.toml"))
    assert any(p.name == "b_honey_bee_tau.toml" for p in studies)
    for path in studies:
        study = load_study(path)  # raises a one-line error for a bad key, range or step
        spec = study.spec()
        assert spec.steps > 0
    tau = load_study(REPO / "designs" / "tuning" / "b_honey_bee_tau.toml")
    assert tau.objective.metrics() == {"tau"} and tau.objective.steps() == {200, 800}
