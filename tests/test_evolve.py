"""The evolution: three generations on a tiny world, resumed, and its controller run by name."""

import json
import subprocess
import sys

import numpy as np
import pytest

from epuck_swarm.errors import ConfigError
from epuck_swarm.policy import Network, genome_size
from epuck_swarm.runspec import RunSpec
from epuck_swarm.trial import run_one
from tests.helpers import require

TINY = [
    "--size", "10", "--density", "0.3", "--swarm-density", "0.4", "--steps", "25",
    "--population", "4", "--seeds", "0,1", "--quiet",
]  # fmt: skip


@pytest.fixture(scope="module")
def evolved(tmp_path_factory):
    require("cmaes")
    from epuck_swarm.analysis import evolve

    out = tmp_path_factory.mktemp("evo")
    flags = ["--out", str(out), "--generations", "3", *TINY, "--baselines", "naive"]
    assert evolve.main(flags) == 0
    return out


@pytest.mark.slow
def test_three_generations_leave_a_journal_a_curve_and_a_network(evolved):
    lines = (evolved / "evaluations.jsonl").read_text().splitlines()
    assert len(lines) == 3 * 4 * 2
    history = json.loads((evolved / "history.json").read_text())
    assert [h["generation"] for h in history] == [0, 1, 2]
    assert history[-1]["evaluations"] == 24 and history[-1]["core_seconds"] > 0
    assert (evolved / "curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert set(json.loads((evolved / "baselines.json").read_text())) == {"naive"}
    best = json.loads((evolved / "best.json").read_text())
    assert best["format"] == "epuck-swarm network" and best["action"] == "heading"
    with np.load(evolved / "best.npz", allow_pickle=False) as data:
        assert sorted(data.files) == ["W0", "W1", "b0", "b1"]
    assert not (evolved / "candidates" / "g0002").exists()  # cleared once evaluated


@pytest.mark.slow
def test_the_saved_controller_runs_by_name_in_python_and_on_the_command_line(evolved):
    weights = str(evolved / "best.npz")
    spec = RunSpec(algorithm="evolved", size=10, steps=15, params={"evolved": {"weights": weights}})
    a, b = run_one(spec, 3), run_one(spec, 3)
    same = [json.dumps(r.final() | {"wall_seconds": 0}, sort_keys=True) for r in (a, b)]
    assert same[0] == same[1]  # as JSON: a measure with no sample is NaN, which != itself
    out = subprocess.run(
        [sys.executable, "-m", "epuck_swarm", "run", "--algorithm", "evolved", "--param",
         f"evolved.weights={weights}", "--size", "10", "--steps", "10", "--quiet", "--json"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["algorithm"] == "evolved"
    # a heading network runs on the grid too; a wheel-speed one drives the continuous body only
    on_grid = RunSpec(algorithm="evolved", backend="grid", size=10, steps=10,
                      params={"evolved": {"weights": weights}})  # fmt: skip
    assert run_one(on_grid, 3).algorithm == "evolved"
    head = Network.load(weights)
    wheels = Network.from_genome(
        np.zeros(genome_size(head.encoding, "wheels", head.hidden)), head.encoding, "wheels",
        head.hidden, 6.0,
    )  # fmt: skip
    path = str(wheels.save(evolved / "wheels.npz"))
    with pytest.raises(ConfigError, match="--backend"):
        RunSpec(algorithm="evolved", backend="grid", params={"evolved": {"weights": path}})


@pytest.mark.slow
def test_a_resumed_evolution_replays_the_journal_and_runs_only_what_is_new(evolved, tmp_path):
    import shutil

    from epuck_swarm.analysis import evolve

    copy = tmp_path / "evo"
    shutil.copytree(evolved, copy)
    lines = (copy / "evaluations.jsonl").read_text().splitlines()
    (copy / "evaluations.jsonl").write_text("\n".join(lines[:-3]) + '\n{"torn')  # killed
    settings = json.loads((copy / "evolve.json").read_text())
    s = evolve.Settings(**{k: tuple(v) if isinstance(v, list) else v for k, v in settings.items()})
    summary = evolve.evolve(copy, s, 4, progress=False)
    assert summary["executed_now"] == 3 + 4 * 2
    replayed = json.loads((copy / "history.json").read_text())
    first = json.loads((evolved / "history.json").read_text())
    assert [h["best"] for h in replayed[:3]] == [h["best"] for h in first]
    assert len(replayed) == 4


@pytest.mark.slow
def test_other_settings_in_the_same_directory_are_refused_in_one_line(evolved, capsys):
    from epuck_swarm.analysis import evolve

    flags = ["--out", str(evolved), "--generations", "3", *TINY, "--population", "6"]
    assert evolve.main(flags) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: --out") and "population" in err and "\n" not in err


def test_bad_flags_are_one_line_errors(tmp_path, capsys):
    require("cmaes")
    from epuck_swarm.analysis import evolve

    for flags, field in (
        (["--population", "1"], "--population"),
        (["--action", "legs"], "--action"),
        (["--backend", "grid", "--action", "wheels"], "--backend"),  # wheels on the grid
        (["--size", "3"], "--size"),
        (["--hidden", "a"], "--hidden"),
    ):
        assert evolve.main(["--out", str(tmp_path / "x"), *flags]) == 2
        assert capsys.readouterr().err.startswith(f"error: {field}")


@pytest.mark.slow
def test_init_starts_the_search_at_a_networks_weights_and_refuses_another_shape(evolved, tmp_path):
    from epuck_swarm.analysis import evolve

    best = str(evolved / "best.npz")
    settings = json.loads((evolved / "evolve.json").read_text())
    fields = {k: tuple(v) if isinstance(v, list) else v for k, v in settings.items()}
    s = evolve.Settings(**fields, init=best)
    assert np.array_equal(s.start(), Network.load(best).genome())
    assert s.as_json()["init"] == best and "init" not in evolve.Settings(**fields).as_json()
    summary = evolve.evolve(tmp_path / "on", s, 1, progress=False)
    assert summary["evaluations"] == 4 * 2
    with pytest.raises(ConfigError, match="--init"):
        evolve.Settings(**{**fields, "hidden": (5,)}, init=best).check()


def test_each_backend_runs_its_own_shipped_network_by_default():
    """The grid's heading network delivers nothing on the body: the continuous default differs."""
    from epuck_swarm.controllers.evolved import network

    for backend, weights, form in (("grid", "shipped", "heading"),
                                   ("continuous", "shipped-continuous", "wheels")):  # fmt: skip
        result = run_one(RunSpec(algorithm="evolved", backend=backend, size=12, steps=3), 0)
        assert result.config["evolved"]["weights"] == weights
        assert network(weights).form == form
    # named explicitly, the grid's network runs on the body too
    spec = RunSpec(algorithm="evolved", backend="continuous", size=12, steps=3,
                   params={"evolved": {"weights": "shipped"}})  # fmt: skip
    assert run_one(spec, 0).config["evolved"]["weights"] == "shipped"
