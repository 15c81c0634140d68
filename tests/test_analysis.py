"""Every algorithms.md §7 formula against small examples computed by hand."""

import math

import numpy as np
import pandas as pd
import pytest
from epuck_swarm.analysis.behaviour import budget_table, mean_series, series_columns
from epuck_swarm.analysis.efficiency import efficiency_table
from epuck_swarm.analysis.flexibility import ONE_LEVEL, flexibility, flexibility_from_matrix
from epuck_swarm.analysis.frame import missing_cells, planned_cells, tidy
from epuck_swarm.analysis.report import build_report
from epuck_swarm.analysis.scalability import choose_size, scalability
from epuck_swarm.analysis.wins import compare, losses_by_factor, wins_losses


def rows(**cols):
    n = max(len(v) for v in cols.values() if isinstance(v, list))
    base = {
        "variant": "a",
        "size": 500,
        "density": 0.2,
        "ratio": 0.5,
        "distribution": "uniform",
        "tau": 0.5,
        "swarm_density": 0.5,
        "E_NP": 0.5,
    }
    base.update(cols)
    return pd.DataFrame({k: v if isinstance(v, list) else [v] * n for k, v in base.items()})


# --- efficiency -----------------------------------------------------------------------------


def test_efficiency_means_skip_nan():
    df = rows(variant=["a", "a", "a", "b"], E_P=[0.2, 0.4, np.nan, 1.0])
    t = efficiency_table(df).set_index("variant")
    assert t.loc["a", "E_P_mean"] == pytest.approx(0.3)
    assert t.loc["a", "n_E_P"] == 2 and t.loc["a", "runs"] == 3
    assert t.loc["b", "E_P_mean"] == 1.0


# --- wins and losses ------------------------------------------------------------------------


def test_compare_decides_by_one_sided_tests():
    lo, hi = [0.1, 0.2, 0.3, 0.4, 0.5], [0.6, 0.7, 0.8, 0.9, 1.0]
    assert compare(hi, lo) == 1
    assert compare(lo, hi) == -1
    assert compare(lo, lo) == 0


def test_compare_ties_and_zero_efficiency_give_no_decision():
    assert compare([0.0] * 5, [0.0] * 5) == 0  # all tied: p = 1
    assert compare([0.5] * 5, [0.5, 0.5, 0.5, 0.5, 0.6]) == 0
    assert compare([np.nan, np.nan], [0.1, 0.2]) == 0  # nothing finite on one side


LO, MID, HI = [0.1, 0.2, 0.3, 0.4, 0.5], [0.3, 0.35, 0.4, 0.45, 0.5], [0.9, 0.91, 0.92, 0.93, 0.94]


def two_cells() -> pd.DataFrame:
    """Cell 1 (p = 0.2): c beats a and b; a vs b undecided. Cell 2 (p = 0.5): a and c beat b;
    c ties with a."""
    variants = ["a"] * 5 + ["b"] * 5 + ["c"] * 5
    cell1 = rows(variant=variants, E_P=LO + MID + HI, density=0.2)
    cell2 = rows(variant=variants, E_P=HI + LO + HI, density=0.5)
    return pd.concat([cell1, cell2], ignore_index=True)


def test_wins_losses_percentages_by_hand():
    lo, mid = LO, MID
    res = wins_losses(two_cells())
    t = res.table.set_index("variant")
    assert (t["comparisons"] == 4).all()  # 2 cells x 2 rivals
    assert t.loc["a", "wins"] == 1 and t.loc["a", "losses"] == 1
    assert t.loc["b", "wins"] == 0 and t.loc["b", "losses"] == 3  # to c twice, to a once
    assert t.loc["c", "wins"] == 3 and t.loc["c", "losses"] == 0
    assert t.loc["c", "wins_pct"] == 75.0 and t.loc["b", "losses_pct"] == 75.0
    assert len(res.pairs) == 6
    assert res.pairs.loc[0, "A12"] == pytest.approx(
        sum((x > y) + 0.5 * (x == y) for x in lo for y in mid) / 25
    )


def test_losses_by_factor_counts_each_side_and_names_the_rival():
    res = wins_losses(two_cells())
    t = losses_by_factor(res.pairs, ["density"]).set_index(["variant", "level"])
    assert (t["comparisons"] == 2).all() and set(t["factor"]) == {"density"}
    # b: lost to c at p = 0.2 (a vs b undecided there), to a and c at p = 0.5
    assert t.loc[("b", 0.2), "losses"] == 1 and t.loc[("b", 0.2), "lost_to"] == "c 1"
    assert t.loc[("b", 0.5), "losses"] == 2 and t.loc[("b", 0.5), "losses_pct"] == 100.0
    assert set(t.loc[("b", 0.5), "lost_to"].split(", ")) == {"a 1", "c 1"}
    assert t.loc[("a", 0.2), "lost_to"] == "c 1" and t.loc[("a", 0.5), "losses"] == 0
    assert t.loc[("c", 0.2), "losses"] == 0 and t.loc[("c", 0.5), "lost_to"] == ""
    assert t["losses"].sum() == res.table["losses"].sum()
    assert t["wins"].sum() == res.table["wins"].sum() == t["losses"].sum()  # a win is a loss
    assert t.loc[("c", 0.2), "wins"] == 2 and t.loc[("c", 0.2), "wins_pct"] == 100.0


def test_wins_losses_skip_r0_and_missing_cells():
    r0 = rows(variant=["a", "b"], E_P=[np.nan, np.nan], ratio=0.0)
    only_a = rows(variant=["a"], E_P=[0.3], ratio=0.5, density=0.9)
    res = wins_losses(pd.concat([r0, only_a], ignore_index=True))
    assert (res.table["comparisons"] == 0).all()
    assert any("r = 0" in n for n in res.notes)
    assert any("missing" in n for n in res.notes)


# --- flexibility ----------------------------------------------------------------------------


def test_flexibility_formula_by_hand():
    # Z: rows tau 0.2, 0.8; columns r 0.25, 0.75
    z = pd.DataFrame([[0.8, 0.2], [0.4, 0.5]], index=[0.2, 0.8], columns=[0.25, 0.75])
    res = flexibility_from_matrix(z)
    # u = 0.25: best tau 0.2, F = (|0.8-0.8| + |0.8-0.2|)/0.8 = 0.75
    # u = 0.75: best tau 0.8, F = (|0.5-0.4| + 0)/0.5 = 0.2
    assert res.per_level[0.25] == pytest.approx(0.75)
    assert res.per_level[0.75] == pytest.approx(0.2)
    assert res.value == pytest.approx((0.75 + 0.2) / 2)
    assert res.best_tau[0.25] == 0.2 and res.best_tau[0.75] == 0.8


def test_flexibility_from_runs_skips_r0_and_averages_runs():
    df = rows(
        tau=[0.2, 0.2, 0.2, 0.8, 0.8, 0.2, 0.2],
        ratio=[0.25, 0.25, 0.75, 0.25, 0.75, 0.0, 0.0],
        E_P=[0.7, 0.9, 0.2, 0.4, 0.5, np.nan, np.nan],
    )
    res = flexibility(df, "ratio")
    assert list(res.matrix.columns) == [0.25, 0.75]  # r = 0 gone
    assert res.value == pytest.approx((0.75 + 0.2) / 2)
    assert any("r = 0 skipped" in n for n in res.notes)


def test_flexibility_ties_take_the_first_tau():
    z = pd.DataFrame([[0.5, 0.1], [0.5, 0.5]], index=[0.2, 0.8], columns=["gaussian", "vein"])
    res = flexibility_from_matrix(z, "distribution")
    assert res.best_tau["gaussian"] == 0.2  # tie at 0.5: the smaller tau(0)
    assert res.per_level["gaussian"] == pytest.approx(0.4 / 0.5)


def test_flexibility_zero_best_efficiency_is_undefined_and_left_out():
    z = pd.DataFrame([[0.0, 0.4], [0.0, 0.2]], index=[0.2, 0.8], columns=[0.25, 0.75])
    res = flexibility_from_matrix(z)
    assert math.isnan(res.per_level[0.25])
    assert res.per_level[0.75] == pytest.approx(0.4 / 0.4)  # (0 + |0.4 - 0|)/0.4
    assert res.value == pytest.approx(1.0)
    assert any("division by zero" in n for n in res.notes)


def test_flexibility_missing_cells_are_skipped_and_listed():
    z = pd.DataFrame([[0.8, np.nan], [0.4, 0.5]], index=[0.2, 0.8], columns=[0.25, 0.75])
    res = flexibility_from_matrix(z)
    assert res.per_level[0.25] == pytest.approx(0.0)  # |0.8 - NaN| skipped
    assert res.per_level[0.75] == pytest.approx(0.1 / 0.5)
    assert any("1 missing cells" in n for n in res.notes)
    planned = flexibility(
        rows(tau=[0.2], ratio=[0.25], E_P=[0.5]), "ratio", taus=[0.2, 0.8], levels=[0.25, 0.75]
    )
    assert planned.matrix.shape == (2, 2) and math.isnan(planned.per_level[0.75])


def test_flexibility_over_one_level_is_undefined_not_perfect(tmp_path):
    z = pd.DataFrame([[0.8], [0.4]], index=[0.2, 0.8], columns=[0.5])
    res = flexibility_from_matrix(z)
    assert res.one_level and math.isnan(res.value) and math.isnan(res.per_level[0.5])
    assert any("one level of ratio" in n for n in res.notes)
    df = rows(variant=["a"] * 4, tau=[0.2, 0.2, 0.8, 0.8], E_P=[0.7, 0.9, 0.3, 0.5])
    text = build_report(df, tmp_path).read_text()
    section = text[text.index("## Flexibility") :]
    flex = pd.read_csv(tmp_path / "flexibility.csv")
    assert flex.loc[0, "F_r"] == flex.loc[0, "F_ε"] == ONE_LEVEL == "n/a (one level)"
    assert ONE_LEVEL in section.split("CSV:")[0]
    assert (pd.read_csv(tmp_path / "flexibility_levels.csv")["F_u"] == ONE_LEVEL).all()


# --- scalability ----------------------------------------------------------------------------


def test_swarm_scalability_formula_and_ratio():
    df = rows(swarm_density=[0.1, 0.1, 0.5, 1.0], E_P=[0.1, 0.3, 0.4, 0.6])
    res = scalability(df, "swarm_density")
    t = res.table.set_index("swarm_density")
    # E = 0.2, 0.4, 0.6; S_i = 0, 1, 2; S_c = 3; ratio 1, 2, 3; ideal 1, 5, 10
    assert t["E"].tolist() == pytest.approx([0.2, 0.4, 0.6])
    assert t["S_i"].tolist() == pytest.approx([0.0, 1.0, 2.0])
    assert t["ratio"].tolist() == pytest.approx([1.0, 2.0, 3.0])
    assert t["reference"].tolist() == pytest.approx([1.0, 5.0, 10.0])
    assert res.value == pytest.approx(3.0) and res.size == 500


def test_problem_scalability_expected_line_and_size_choice():
    df = rows(density=[0.2, 0.5, 0.2], size=[500, 500, 100], E_P=[0.5, 0.25, 0.9])
    res = scalability(df, "density")
    t = res.table.set_index("density")
    assert t["reference"].tolist() == pytest.approx([1.0, 0.4])
    assert res.value == pytest.approx(-0.5)  # only Lambda = 500 rows used
    small = rows(size=[50, 100], E_P=[0.1, 0.2])
    assert choose_size(small)[0] == 100 and "largest" in choose_size(small)[1][0]


def test_scalability_zero_reference_and_missing_levels():
    zero = scalability(rows(swarm_density=[0.1, 0.5], E_P=[0.0, 0.3]), "swarm_density")
    assert math.isnan(zero.value) and zero.table["S_i"].isna().all()
    assert any("division by zero" in n for n in zero.notes)
    gap = scalability(
        rows(swarm_density=[0.5, 1.0], E_P=[0.2, 0.4]), "swarm_density", levels=[0.1, 0.5, 1.0]
    )
    assert gap.value == pytest.approx(1.0)
    assert any("0.1 has no runs" in n for n in gap.notes)
    r0 = scalability(rows(swarm_density=[0.1, 0.5, 0.5], E_P=[0.2, 0.4, np.nan]), "swarm_density")
    assert r0.value == pytest.approx(1.0) and any("r = 0" in n for n in r0.notes)


# --- behaviour ------------------------------------------------------------------------------


def series_rows(budgets=True):
    df = rows(variant=["hb", "hb"], E_P=[0.5, 0.7])
    df["series.t"] = [[0, 200], [0, 200]]
    df["series.tau"] = [[0.0, 1.0], [0.0, 0.5]]
    df["series.E_P"] = [[0.0, 0.5], [0.0, np.nan]]
    df["series.pickup_t"] = [[3, 9, 12], [4]]
    if budgets:
        df["series.t_wait"] = [[0.0, 0.4], [0.0, 0.2]]
        df["series.t_recruitment"] = [[0.0, 0.1], [0.0, 0.3]]
    return df


def test_mean_series_over_runs():
    df = series_rows()
    assert "pickup_t" not in series_columns(df) and "tau" in series_columns(df)
    m = mean_series(df, columns=["tau", "E_P"])
    assert m["tau"].tolist() == pytest.approx([0.0, 0.75])
    assert m["E_P"].tolist() == pytest.approx([0.0, 0.5])  # NaN sample left out
    assert m["runs"].tolist() == [2, 2]


def test_budgets_present_and_absent():
    t = budget_table(series_rows())
    assert t["t_wait"].iloc[0] == pytest.approx(0.3)
    assert t["t_recruitment"].iloc[0] == pytest.approx(0.2)
    assert budget_table(series_rows(budgets=False)).empty


# --- frames, missing cells, the report ------------------------------------------------------


def test_tidy_from_result_columns_and_variants():
    raw = pd.DataFrame(
        {
            "algorithm": ["honey_bee", "naive"],
            "factor.size": [50, 50],
            "cfg.density": [0.2, 0.2],
            "factor.param.honey_bee.t_wait": [300, None],
            "E_P": [0.1, 0.2],
        }
    )
    df = tidy(raw)
    assert df["size"].tolist() == [50, 50] and df["density"].tolist() == [0.2, 0.2]
    assert df["variant"].tolist() == ["honey_bee (t_wait=300)", "naive"]


def test_missing_cells_lists_short_configurations():
    canon = [
        '{"factors":{"size":50},"record_every":200,"steps":10}',
        '{"factors":{"size":100},"record_every":200,"steps":10}',
    ]
    done = pd.DataFrame({"design_config": [canon[0], canon[0], canon[1]]})
    miss = missing_cells(planned_cells(canon), done, runs=2)
    assert miss["size"].tolist() == [100] and miss["runs_done"].tolist() == [1]


def test_report_on_partial_results(tmp_path):
    lo, hi = [0.1, 0.2, 0.3, 0.4, 0.5], [0.6, 0.7, 0.8, 0.9, 1.0]
    df = pd.concat(
        [
            rows(variant=["a"] * 5 + ["b"] * 5, E_P=lo + hi, algorithm="x"),
            rows(variant=["a"], E_P=[np.nan], ratio=0.0, algorithm="x"),
        ],
        ignore_index=True,
    )
    canon = ['{"factors":{"size":50},"record_every":200,"steps":10}']
    path = build_report(df, tmp_path, planned=canon, runs=5)
    text = path.read_text()
    assert "wins" in text and "r = 0 skipped" in text and "largest Λ" not in text
    assert "docs/algorithms.md" in text and "## Efficiency (algorithms.md §7)" in text
    for name in ("wins_losses", "flexibility", "scalability_swarm", "efficiency"):
        assert (tmp_path / f"{name}.csv").is_file()
    assert (tmp_path / "scalability_swarm.png").is_file()
