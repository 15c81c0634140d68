"""``epuck-swarm world generate | info | show``, validation exit codes, and scenario files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from epuck_swarm.worlds import generate
from epuck_swarm.worlds.accessible import accessible
from epuck_swarm.worlds.scenario import SCENARIO_DIR, SPEC_KEYS, load_scenario

from epuck_swarm.cli import main
from epuck_swarm.contract import Kind
from epuck_swarm.runspec import RunSpec
from epuck_swarm.world import load_world

DISTRIBUTIONS = ("uniform", "gaussian", "vein", "clustered")
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def one_line_error(capsys, field: str) -> None:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith("epuck-swarm") and field in err


def gen(tmp_path: Path, distribution: str = "gaussian", *extra: str) -> Path:
    out = tmp_path / f"{distribution}.npz"
    argv = [
        "world",
        "generate",
        "--distribution",
        distribution,
        "--size",
        "40",
        "--density",
        "0.5",
        "--ratio",
        "0.25",
        "--seed",
        "3",
        "--out",
        str(out),
        *extra,
    ]
    assert main(argv) == 0
    return out


@pytest.mark.parametrize("distribution", DISTRIBUTIONS)
def test_generate_writes_the_same_world_as_the_api(tmp_path, capsys, distribution):
    out = gen(tmp_path, distribution)
    w = load_world(out)
    ref = generate(distribution, 40, 0.5, 0.25, 3)
    assert np.array_equal(w.items, ref.items)
    assert w.meta["distribution"] == distribution and w.meta["seed"] == 3
    assert "items: P = 200, NP = 600" in capsys.readouterr().out


def test_info_json_reports_counts_accessible_and_sinks(tmp_path, capsys):
    out = gen(tmp_path)
    capsys.readouterr()
    assert main(["world", "info", str(out), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    w = load_world(out)
    acc = accessible(w.items, w.sinks)
    assert info["size"] == 40
    assert (info["P"], info["NP"]) == (200, 600)
    assert (info["accessible_P"], info["accessible_NP"]) == (acc.P, acc.NP)
    assert info["accessible_ratio"] == pytest.approx(acc.P / (acc.P + acc.NP))
    assert [s["kind"] for s in info["sinks"]] == ["P", "NP"]
    assert info["sinks"][0] == {"kind": "P", "x0": 18, "y0": 0, "x1": 20, "y1": 1}


def test_info_text_and_nan_ratio(tmp_path, capsys):
    out = tmp_path / "empty.npz"
    assert (
        main(
            [
                "world",
                "generate",
                "--size",
                "20",
                "--density",
                "0.0025",
                "--ratio",
                "0",
                "--out",
                str(out),
            ]
        )
        == 0
    )  # one NP item, somewhere
    capsys.readouterr()
    assert main(["world", "info", str(out)]) == 0
    text = capsys.readouterr().out
    assert "Lambda = 20" in text and "sink P: cells x [8, 10), y [0, 1)" in text
    assert main(["world", "info", str(out), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["accessible_ratio"] in (0.0, None)  # NP only; null (NaN) if walled off


def test_show_writes_a_png(tmp_path, capsys):
    out = gen(tmp_path, "clustered")
    png = tmp_path / "pics" / "w.png"
    assert main(["world", "show", str(out), "--out", str(png)]) == 0
    data = png.read_bytes()
    assert data.startswith(PNG_MAGIC) and len(data) > 10_000


@pytest.mark.parametrize(
    ("argv", "field"),
    [
        (["--density", "0"], "--density"),
        (["--density", "1.5"], "--density"),
        (["--density", "0.99"], "--density"),  # more items than free cells at size 40
        (["--ratio", "-0.1"], "--ratio"),
        (["--ratio", "1.01"], "--ratio"),
        (["--size", "6"], "--size"),
        (["--distribution", "spiral"], "--distribution"),
    ],
)
def test_generate_validation_is_one_line_exit_2(tmp_path, capsys, argv, field):
    out = tmp_path / "w.npz"
    assert main(["world", "generate", "--out", str(out), *argv]) == 2
    one_line_error(capsys, field)
    assert not out.exists()


def test_unparsable_flag_is_one_line_exit_2(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        main(["world", "generate", "--density", "lots", "--out", str(tmp_path / "w.npz")])
    assert e.value.code == 2
    one_line_error(capsys, "--density")


def test_corrupt_world_file_is_one_line_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a world")
    assert main(["world", "info", str(bad)]) == 2
    one_line_error(capsys, "FILE")
    assert main(["world", "show", str(tmp_path / "missing.npz"), "--out", "x.png"]) == 2
    one_line_error(capsys, "FILE")


def test_malformed_toml_is_one_line_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('size = 40\ndistribution = "vein\n')
    assert main(["run", str(bad)]) == 2
    one_line_error(capsys, "bad.toml")
    unknown = tmp_path / "unknown.toml"
    unknown.write_text('distribution = "spiral"\nsize = 20\nsteps = 1\n')
    assert main(["run", str(unknown), "--quiet"]) == 2
    one_line_error(capsys, "--distribution")


def test_scenario_a_and_b_set_every_parameter():
    for name in ("scenario_a", "scenario_b"):
        sc = load_scenario(SCENARIO_DIR / f"{name}.toml")
        assert set(sc.spec) == set(SPEC_KEYS) - {"world", "controller"} | {"params"}
        assert sc.seed is not None and sc.runs == 30 and sc.description
        assert sc.spec["algorithm"] == "honey_bee"
        assert (sc.spec["steps"], sc.spec["record_every"]) == (10_000, 200)
    a = load_scenario(SCENARIO_DIR / "scenario_a.toml").spec
    assert (a["distribution"], a["ratio"], a["tau"]) == ("uniform", 0.75, 0.0)
    b = load_scenario(SCENARIO_DIR / "scenario_b.toml").spec
    assert (
        b["distribution"],
        b["ratio"],
        b["density"],
        b["size"],
        b["tau"],
        b["swarm_density"],
    ) == ("gaussian", 0.2, 0.9, 100, 0.8, 0.5)
    text = (SCENARIO_DIR / "scenario_a.toml").read_text()
    assert "not stated" in text  # Lambda, p and c: the source is silent, the file says so


@pytest.mark.parametrize("distribution", DISTRIBUTIONS)
def test_quick_look_files_build_a_run_of_their_distribution(distribution):
    sc = load_scenario(SCENARIO_DIR / f"{distribution}.toml")
    spec = RunSpec(**sc.spec)
    assert spec.distribution == distribution and spec.algorithm == "naive"
    from epuck_swarm.plan import resolve

    world = resolve(spec, sc.seed).world
    assert world.meta["distribution"] == distribution
    assert world.count(Kind.P) + world.count(Kind.NP) == round(spec.density * spec.size**2)


@pytest.mark.parametrize("source", ["vein.toml", "world"])
def test_run_accepts_a_quick_look_file_or_a_world_file(tmp_path, capsys, source):
    path = SCENARIO_DIR / source if source.endswith(".toml") else gen(tmp_path, "vein")
    capsys.readouterr()
    assert (
        main(["run", str(path), "--steps", "3", "--quiet", "--json", "--swarm-density", "0.25"])
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert out["config"]["world_meta"]["distribution"] == "vein"
    assert out["runs"][0]["items_P"] > 0
