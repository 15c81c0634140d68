"""analysis/campaign_cost.py on a tiny grid design: every stratum timed, the sums exact."""

import json

import pytest
from epuck_swarm.analysis import campaign_cost

from epuck_swarm.design import load_design

pytestmark = pytest.mark.slow

DESIGN = """\
description = "campaign cost test"
runs = 3
steps = 400
seed = 2

[factors]
algorithm = ["naive", "desert_ant"]
backend = ["grid"]
size = [20, 30]
density = [0.2]
swarm_density = [0.3, 0.5]
"""


def test_a_tiny_design_costs_what_its_strata_add_up_to(tmp_path, capsys):
    path = tmp_path / "d.toml"
    path.write_text(DESIGN)
    out = tmp_path / "cost.json"
    argv = [
        str(path),
        "--out",
        str(out),
        "--short",
        "10",
        "--long",
        "150",
        "--repeat",
        "2",
        "--cores",
        "4",
    ]
    assert campaign_cost.main(argv) == 0
    result = json.loads(out.read_text())
    summary, points = result["summary"], result["points"]
    assert len(points) == 4  # one configuration per (Λ, c)
    assert {(p["size"], p["swarm_density"]) for p in points} == {
        (20, 0.3), (20, 0.5), (30, 0.3), (30, 0.5)
    }  # fmt: skip
    design = load_design(path)
    robots = [campaign_cost.robots(c) for c in design.configurations()]
    assert summary["runs"] == 8 * 3
    assert summary["robot_steps"] == pytest.approx(3 * 400 * sum(robots))
    assert summary["core_hours"] > 0
    assert sum(summary["share_by_size"].values()) == pytest.approx(1)
    assert summary["wall_hours"] >= summary["core_hours"] / 4
    assert summary["robot_steps_per_cpu_s"] == pytest.approx(
        summary["robot_steps"] / (summary["core_hours"] * 3600)
    )
    assert '"core_hours"' in capsys.readouterr().out


def test_short_must_be_shorter_than_long(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        campaign_cost.main(
            ["x.toml", "--out", str(tmp_path / "o"), "--short", "50", "--long", "50"]
        )
    assert e.value.code == 2
    assert "--short 50 and --long 50: need 0 < short < long" in capsys.readouterr().err


def test_under_replicate_it_runs_a_cell_per_stratum_and_prints_both_figures(tmp_path, capsys):
    path = tmp_path / "d.toml"
    path.write_text(DESIGN)
    rule = tmp_path / "rule.toml"
    rule.write_text("[replicate]\nhalfwidth = 0.05\nmin_runs = 2\nmax_runs = 3\n")
    out = tmp_path / "cost.json"
    argv = [str(path), "--out", str(out), "--short", "10", "--long", "150", "--repeat", "2"]
    argv += ["--replicate", str(rule), "--replicate-steps", "60"]
    assert campaign_cost.main(argv) == 0
    summary = json.loads(out.read_text())["summary"]
    adaptive = summary["replicate"]
    cells = adaptive["cells"]
    assert len(cells) == 4 and all(2 <= c["runs"] <= 3 for c in cells)  # one per (Λ, c)
    # each stratum holds one cell of two algorithms, counted at its sampled cell's count
    assert adaptive["runs"] == pytest.approx(sum(2 * c["runs"] for c in cells))
    assert adaptive["count_steps"] == 60 and summary["runs"] == 8 * 3
    assert 0 < adaptive["core_hours"] <= summary["core_hours"]
    assert adaptive["share_of_core_hours"] == pytest.approx(
        adaptive["core_hours"] / summary["core_hours"]
    )
    printed = capsys.readouterr().out
    assert "with 3 runs per configuration;" in printed and "under [replicate]" in printed


def test_a_replicate_file_without_the_table_is_one_line(tmp_path, capsys):
    path = tmp_path / "d.toml"
    path.write_text(DESIGN)
    rule = tmp_path / "rule.toml"
    rule.write_text("runs = 3\n")
    assert (
        campaign_cost.main([str(path), "--out", str(tmp_path / "o"), "--replicate", str(rule)]) == 2
    )
    assert "a TOML file with a [replicate] table" in capsys.readouterr().err
