"""Adaptive replication: the rule, the [replicate] table, the cells and the sweep's plan."""

import math
import tomllib

import pytest
from scipy import stats

from epuck_swarm.cli import main
from epuck_swarm.design import parse_design
from epuck_swarm.errors import ConfigError
from epuck_swarm.replicate import (
    Plan,
    Replicate,
    cell_key,
    cells,
    decide,
    estimate,
    parse_replicate,
    select,
)
from epuck_swarm.sweep import run_cost

RULE = Replicate(halfwidth=0.1, min_runs=3, max_runs=6)


def adaptive(factors, **replicate):
    table = {"halfwidth": 0.1, "min_runs": 3, "max_runs": 6, **replicate}
    return parse_design({"steps": 50, "replicate": table, "factors": factors})


def test_the_interval_is_scipys_t_interval():
    xs = [0.31, 0.42, 0.29, 0.5, 0.37, 0.33]
    est = estimate(xs, 0.9)
    low, high = stats.t.interval(0.9, len(xs) - 1, loc=est.mean, scale=stats.sem(xs))
    assert est.mean == pytest.approx(sum(xs) / 6)
    assert est.halfwidth == pytest.approx((high - low) / 2, rel=1e-12)
    assert est.finite == est.runs == 6


def test_nan_values_are_left_out_and_an_undefined_measure_meets_any_target():
    assert estimate([math.nan, 0.2, 0.4], 0.95).finite == 2
    assert estimate([math.nan] * 4, 0.95).meets(RULE)  # E_P with no P item: nothing to estimate
    one = estimate([math.nan, 0.3, math.nan], 0.95)
    assert one.halfwidth == math.inf and not one.meets(RULE)


def test_the_count_is_the_smallest_n_whose_first_n_runs_meet_the_target_in_every_column():
    tight = dict(enumerate([0.5, 0.5, 0.5, 0.5, 0.5, 0.5]))
    loose = dict(enumerate([0.4, 0.6, 0.5, 0.5, 0.5, 0.5]))  # ±0.25, 0.13, then 0.088 at 5
    assert decide([tight], RULE).runs == 3 and decide([tight], RULE).met
    both = decide([tight, loose], RULE)
    assert (both.runs, both.decided, both.met) == (5, True, True)
    wild = dict(enumerate([0.0, 1.0, 0.0, 1.0, 0.0, 1.0]))
    assert decide([wild], RULE) == decide([wild, tight], RULE)  # max_runs, not met
    assert not decide([wild], RULE).met and decide([wild], RULE).runs == 6


def test_an_undecided_cell_names_the_runs_of_its_next_look():
    partial = {0: 0.1, 1: 0.9, 2: 0.5}  # misses the target at 3: the next look needs run 3
    count = decide([partial], RULE)
    assert (count.runs, count.decided) == (4, False)
    assert decide([{0: 0.5, 2: 0.5}], RULE).runs == 3  # run 1 missing: still the first look
    # The values decide, not the order they came in.
    assert decide([dict(reversed(list(partial.items())))], RULE) == count


def test_a_relative_target_scales_with_the_mean():
    rule = Replicate(relative=0.05, min_runs=3, max_runs=10)
    assert rule.target(0.8) == pytest.approx(0.04)
    near = dict(enumerate([0.80, 0.81, 0.79]))  # half-width 0.025 < 0.04
    assert decide([near], rule).runs == 3
    low = dict(enumerate([0.08, 0.09, 0.07]))  # half-width 0.025 > 0.05 x 0.08
    assert decide([low], rule) == decide([low, near], rule)
    assert (decide([low], rule).runs, decide([low], rule).decided) == (4, False)


def test_a_cell_is_a_configuration_without_its_algorithm_and_controller_parameters():
    d = adaptive(
        {
            "algorithm": ["naive", "honey_bee"],
            "param.honey_bee.t_wait": [200, 300],
            "param.navigation.depth": [4.0, 5.0],
            "size": [12],
        }
    )
    groups = cells(d.configurations())
    assert [len(g) for g in groups] == [3, 3]  # naive + two honey bees, per depth
    for g in groups:
        assert len({cell_key(c) for c in g}) == 1
        assert len({dict(cell_key(c))["param.navigation.depth"] for c in g}) == 1


@pytest.mark.parametrize(
    "table, runs, field",
    [
        ("a string", None, "design: replicate"),
        ({"halfwidth": 0.1, "alpha": 1}, None, "design: replicate.alpha"),
        ({}, None, "design: replicate"),
        ({"halfwidth": 0.1, "relative": 0.1}, None, "design: replicate"),
        ({"halfwidth": -0.1}, None, "design: replicate.halfwidth"),
        ({"relative": float("inf")}, None, "design: replicate.relative"),
        ({"halfwidth": 0.1, "measure": "speed"}, None, "design: replicate.measure"),
        ({"halfwidth": 0.1, "confidence": 1.0}, None, "design: replicate.confidence"),
        ({"halfwidth": 0.1, "min_runs": 1}, None, "design: replicate.min_runs"),
        ({"halfwidth": 0.1, "min_runs": 6, "max_runs": 5}, None, "design: replicate.max_runs"),
        ({"halfwidth": 0.1, "max_runs": 20}, 30, "design: runs"),
    ],
)
def test_a_bad_replicate_table_is_one_error_naming_its_key(table, runs, field):
    with pytest.raises(ConfigError) as e:
        parse_replicate(table, "design", runs)
    assert e.value.field == field


def test_runs_is_max_runs_and_defaults_it():
    assert parse_replicate({"halfwidth": 0.1}, "d", 12).max_runs == 12
    d = adaptive({"size": [12]})
    assert d.runs == 6 and d.replicate == Replicate(halfwidth=0.1, min_runs=3, max_runs=6)
    again = parse_design(tomllib.loads(d.to_toml()))
    assert again == d


def test_replicate_is_refused_with_checkpoints(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('steps = 50\nfrom = "x.ckpt"\n[replicate]\nhalfwidth = 0.1\n')
    with pytest.raises(ConfigError) as e:
        parse_design(tomllib.loads(bad.read_text()), "bad.toml")
    assert e.value.field == "bad.toml: replicate"


def test_the_command_line_prints_one_line_and_exits_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("steps = 50\n[replicate]\nrelative = 0\n[factors]\nsize = [12]\n")
    assert main(["sweep", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "replicate.relative" in err[0] and "a number > 0" in err[0]


@pytest.mark.parametrize("paired", [(), ("algorithm",)])
def test_run_of_is_the_run_that_runs_of_yields(paired):
    d = adaptive({"algorithm": ["naive", "desert_ant"], "size": [12, 14]}, max_runs=4)
    d = d.paired(paired) if paired else d
    runs = list(d.runs_of())
    assert runs == [d.run_of(r.config, r.index) for r in runs]


def row(run, value, status="ok"):
    return {"run_id": run.run_id, "status": status, "E_P": value}


def test_the_plan_issues_the_first_look_then_one_run_per_configuration_while_missing():
    d = adaptive({"algorithm": ["naive", "desert_ant"], "size": [12]})
    plan = Plan(d, {}, run_cost)
    first = list(plan)
    assert sorted((r.config.as_dict()["algorithm"], r.index) for r in first) == sorted(
        (a, i) for a in ("naive", "desert_ant") for i in range(3)
    )
    assert list(plan) == []  # dry while the first look is in flight
    for r in first:  # wide apart: the look at 3 misses the target
        plan.land(r, row(r, [0.0, 1.0, 0.5][r.index]))
    for look in (3, 4, 5):  # 0.5 from then on: the spread of the first three keeps it wide
        nxt = list(plan)
        assert sorted(r.index for r in nxt) == [look, look]
        assert plan.needed() == 2 * (look + 1) and plan.bound() == 12
        for r in nxt:
            plan.land(r, row(r, 0.5))
    assert list(plan) == [] and plan.undecided() == 0
    assert plan.needed() == plan.bound() == 12  # decided at max_runs


def test_a_failed_run_holds_its_cell_and_the_plan_resumes_from_finished_values():
    d = adaptive({"algorithm": ["naive"], "size": [12, 14]})
    plan = Plan(d, {}, run_cost)
    first = list(plan)
    assert len(first) == 6
    doomed = first[0]
    for r in first:
        plan.land(r, row(r, 0.5) if r is not doomed else row(r, None, "error"))
    assert list(plan) == [] and plan.undecided() == 1  # no retry in this invocation
    # A new invocation starts from the finished values and retries only the failed run.
    found = {}
    for r in first[1:]:
        found.setdefault(r.config.config_id, {})[r.index] = (r.run_id, 0.5)
    again = Plan(d, found, run_cost)
    assert [r.run_id for r in again] == [doomed.run_id] and again.finished == 5


def test_finished_runs_of_another_base_seed_are_not_reused():
    d = adaptive({"size": [12]})
    other = parse_design(
        {"steps": 50, "seed": 9, "replicate": {"halfwidth": 0.1, "min_runs": 3, "max_runs": 6},
         "factors": {"size": [12]}}
    )  # fmt: skip
    found = {}
    for r in list(Plan(other, {}, run_cost)):
        found.setdefault(r.config.config_id, {})[r.index] = (r.run_id, 0.5)
    assert len(list(Plan(d, found, run_cost))) == 3  # same config_id, other run ids


def test_select_keeps_each_cells_count_and_counts_the_surplus():
    import pandas as pd

    d = adaptive({"algorithm": ["naive", "desert_ant"], "size": [12]})
    rows = []
    for cfg in d.configurations():  # 6 runs each, as a fixed design of 6 would leave
        for i in range(6):
            r = d.run_of(cfg, i)
            rows.append({"run_id": r.run_id, "config_id": cfg.config_id, "run_index": i,
                         "E_P": [0.4, 0.6, 0.5, 0.5, 0.5, 0.5][i]})  # fmt: skip
    sel = select(d, pd.DataFrame(rows))
    count = decide([{i: r["E_P"] for i, r in enumerate(rows[:6])}], d.replicate)
    assert count.decided and count.runs == 5  # half-widths 0.25, 0.13, then 0.088
    assert len(sel.rows) == 2 * count.runs and sel.surplus == 12 - 2 * count.runs
    assert set(sel.table["runs"]) == {count.runs} and set(sel.table["status"]) == {"met"}
    assert (sel.table["halfwidth"] <= sel.table["target"]).all()
