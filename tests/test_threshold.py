"""The response-threshold foragers (fixed and learned), driven with hand-built Perceptions."""

import json
import math
from dataclasses import replace

import numpy as np
import pytest
from epuck_swarm.controllers.response import Stimuli, learned, response
from epuck_swarm.controllers.threshold import (
    ThresholdForager,
    ThresholdParams,
    build_swarm,
    swarm_measures,
)
from epuck_swarm.controllers.threshold_learning import (
    LearningThresholdForager,
    ThresholdLearningParams,
)

from epuck_swarm.cli import main
from epuck_swarm.contract import Kind
from epuck_swarm.errors import ConfigError
from epuck_swarm.testing import feed, perceive, rng, seen

#: The tests' own baseline, independent of the tuned defaults: equal thresholds for every
#: robot (no spread), a long stimulus window and a decision every 10 steps.
BASE = dict(theta_p=0.2, theta_np=0.5, theta_spread=0.0, stimulus_window=50.0, t_decide=10)
FIXED = ThresholdParams(**BASE)
LEARNING = ThresholdLearningParams(**BASE)

P_IN_VIEW = perceive(camera=[seen(Kind.P, distance=4.0)])
NP_IN_VIEW = perceive(camera=[seen(Kind.NP, distance=4.0)])
NOTHING = perceive()


def robot(kind=Kind.P, seed=1, **changes) -> ThresholdForager:
    return ThresholdForager(replace(FIXED, **changes), rng(seed), kind)


def learner(kind=Kind.P, seed=1, **changes) -> LearningThresholdForager:
    return LearningThresholdForager(replace(LEARNING, **changes), rng(seed), kind)


# -- the model -------------------------------------------------------------------------


def test_the_response_is_bonabeaus_formula():
    assert response(0.0, 0.3, 2) == 0.0
    assert response(0.3, 0.3, 2) == pytest.approx(0.5)
    assert response(0.6, 0.3, 2) == pytest.approx(0.36 / (0.36 + 0.09))
    assert response(0.6, 0.3, 4) == pytest.approx(0.6**4 / (0.6**4 + 0.3**4))
    assert response(0.1, 0.0, 2) == 1.0  # a zero threshold responds to any stimulus
    values = [response(s / 20, 0.4, 2) for s in range(21)]
    assert values == sorted(values)  # rises with the stimulus
    assert response(0.5, 0.2, 2) > response(0.5, 0.6, 2)  # falls with the threshold


def test_a_stimulus_rises_while_its_items_are_in_view_and_falls_after():
    s = Stimuli(window=4.0)
    expected = 0.0
    for _ in range(6):
        s.sense(P_IN_VIEW)
        expected += (1.0 - expected) / 4.0
        assert s.p == pytest.approx(expected) and s.np == 0.0
    high = s.p
    for _ in range(6):
        s.sense(NP_IN_VIEW)
        expected -= expected / 4.0
    assert s.p == pytest.approx(expected) and s.p < high and s.np > 0.8
    both = perceive(camera=[seen(Kind.NP), seen(Kind.P), seen(Kind.ROBOT), seen(Kind.P)])
    before = (s.p, s.np)
    s.sense(both)  # one sighting per kind per step, however many items
    assert s.p == pytest.approx(before[0] + (1 - before[0]) / 4)
    assert s.np == pytest.approx(before[1] + (1 - before[1]) / 4)
    assert s.of(Kind.P) == s.p and s.of(Kind.NP) == s.np


def test_searching_in_vain_lowers_the_own_task_stimulus():
    r = robot(Kind.P, stimulus_window=10.0, t_decide=1000)
    feed(r, P_IN_VIEW, 1)  # it sees P once (then loads: the grip is out of this test)
    r._switch(r._state.EXPLORE)  # back to searching
    start = r.stimuli.p
    feed(r, NOTHING, 30)
    assert r.stimuli.p == pytest.approx(start * 0.9**30)


# -- decisions ---------------------------------------------------------------------------


def share_switched(kind, perception, steps, n=3000, **changes) -> float:
    """The share of n robots (seeds 0..n-1) whose item type changed within ``steps``."""
    switched = 0
    for seed in range(n):
        r = robot(kind, seed=seed, **changes)
        feed(r, perception, steps)
        switched += r.item_type != kind
    return switched / n


def within(observed: float, p: float, n: int = 3000) -> bool:
    """observed within 4 binomial standard deviations of p."""
    return abs(observed - p) <= 4 * math.sqrt(p * (1 - p) / n) + 1e-12


def test_an_np_forager_takes_up_p_with_the_response_probability():
    # window 4: one step of seeing P sets s_P = 1/4; the decision falls on that step
    changes = dict(stimulus_window=4.0, t_decide=1, theta_p=0.2)
    p = response(0.25, 0.2, 2.0)
    assert within(share_switched(Kind.NP, P_IN_VIEW, 1, **changes), p)
    changes["exponent"] = 6.0
    assert within(share_switched(Kind.NP, P_IN_VIEW, 1, **changes), response(0.25, 0.2, 6.0))


def test_a_p_forager_takes_up_np_only_when_p_did_not_win_first():
    changes = dict(stimulus_window=4.0, t_decide=1, theta_np=0.3)
    # only NP in view: s_P = 0, so the P draw never succeeds and NP is taken with T_NP
    assert within(share_switched(Kind.P, NP_IN_VIEW, 1, **changes), response(0.25, 0.3, 2.0))
    # both in view: P is considered first, so a P forager leaves P with (1 - T_P) T_NP
    both = perceive(camera=[seen(Kind.NP, distance=4.0), seen(Kind.P, distance=5.0)])
    changes["theta_p"] = 0.4
    expected = (1 - response(0.25, 0.4, 2.0)) * response(0.25, 0.3, 2.0)
    r = robot(Kind.P, **changes)
    r.act(both)
    assert r.state == "load"  # it sees its own type: the desert ant's explore loads it
    share = 0.0
    for seed in range(3000):  # the decision before the explore step, from a fresh robot
        r = robot(Kind.P, seed=seed, **changes)
        r.stimuli.sense(both)
        r._decide()
        share += r.item_type == Kind.NP
    assert within(share / 3000, expected)


def test_decisions_come_every_t_decide_steps_and_never_while_loaded():
    r = robot(Kind.NP, t_decide=5, theta_p=0.01)  # T_P near 1 at any P stimulus
    feed(r, P_IN_VIEW, 4)  # explore sees P (not its type) for 4 steps: no decision yet
    assert r.item_type == Kind.NP and r.state == "explore"
    r.act(P_IN_VIEW)  # the 5th unloaded step decides
    assert r.item_type == Kind.P and r.switches == 1
    carrying = robot(Kind.NP, t_decide=1, theta_p=0.01)
    carrying._switch(carrying._state.HOME)
    feed(carrying, perceive(camera=[seen(Kind.P)], carrying=Kind.NP), 20)
    assert carrying.item_type == Kind.NP and carrying.switches == 0


def test_a_robot_that_changes_type_forgets_its_site():
    r = robot(Kind.NP, t_decide=1, theta_p=0.01)
    r.site = (10.0, 3.0)
    r._switch(r._state.LOCATE)
    r.act(P_IN_VIEW)
    assert r.item_type == Kind.P and r.site is None
    r.act(NOTHING)  # locate without a site explores
    assert r.state == "explore"


def test_thresholds_are_drawn_per_robot_within_the_spread_and_reproducibly():
    params = ThresholdParams(theta_p=0.2, theta_np=0.5, theta_spread=0.5)
    swarm = build_swarm(params, [Kind.P] * 200, [rng(s) for s in range(200)])
    t_p = [r.theta[Kind.P] for r in swarm]
    t_np = [r.theta[Kind.NP] for r in swarm]
    assert 0.1 <= min(t_p) < 0.12 and 0.28 < max(t_p) <= 0.3
    assert 0.25 <= min(t_np) and max(t_np) <= 0.75
    again = build_swarm(params, [Kind.P] * 200, [rng(s) for s in range(200)])
    assert [r.theta for r in again] == [r.theta for r in swarm]
    m = swarm_measures(swarm)
    assert m["switches"] == 0 and m["theta_P_mean"] == pytest.approx(sum(t_p) / 200)


# -- learning ----------------------------------------------------------------------------


def test_learning_lowers_the_task_done_and_raises_the_other():
    assert learned(0.5, True, 0.01, 0.002, 0.0, 1.0) == pytest.approx(0.49)
    assert learned(0.5, False, 0.01, 0.002, 0.0, 1.0) == pytest.approx(0.502)
    assert learned(0.005, True, 0.01, 0.002, 0.02, 1.0) == 0.02
    assert learned(0.999, False, 0.01, 0.002, 0.02, 1.0) == 1.0
    r = learner(Kind.P, xi=0.01, phi=0.002, t_decide=10_000)
    t_p, t_np = r.theta[Kind.P], r.theta[Kind.NP]
    feed(r, NOTHING, 10)
    assert r.theta[Kind.P] == pytest.approx(t_p - 0.1)
    assert r.theta[Kind.NP] == pytest.approx(t_np + 0.02)


def test_learned_thresholds_stay_within_their_bounds():
    r = learner(Kind.P, xi=0.01, phi=0.01, theta_min=0.05, theta_max=0.9, t_decide=10_000)
    feed(r, NOTHING, 500)
    assert r.theta == {Kind.P: 0.05, Kind.NP: 0.9}
    low = learner(Kind.NP, theta_p=0.01, theta_min=0.05)  # drawn below the bound: clipped
    assert low.theta[Kind.P] == 0.05


def test_a_learner_specialises_in_the_work_it_finds():
    """An NP learner among rubble keeps NP; once P is in view it takes P up and keeps it."""
    r = learner(Kind.P, xi=0.005, phi=0.005, t_decide=1, stimulus_window=10.0)
    feed(r, NP_IN_VIEW, 3)  # a P forager among rubble: its NP stimulus rises, it turns NP
    assert r.item_type == Kind.NP
    feed(r, NP_IN_VIEW, 100)
    assert r.theta[Kind.NP] < LEARNING.theta_np < r.theta[Kind.P]


# -- parameters and the command line ------------------------------------------------------


@pytest.mark.parametrize(
    ("field", "value"),
    [("theta_p", 1.5), ("theta_spread", 1.0), ("stimulus_window", 0.5), ("t_decide", 0),
     ("exponent", 0.0), ("theta_np", True)],
)  # fmt: skip
def test_bad_parameters_name_the_field(field, value):
    with pytest.raises(ConfigError, match=f"threshold.{field}"):
        ThresholdParams(**{field: value})


def test_bounds_must_be_ordered():
    with pytest.raises(ConfigError, match="threshold_learning.theta_min"):
        ThresholdLearningParams(theta_min=0.6, theta_max=0.5)
    with pytest.raises(ConfigError, match="threshold_learning.xi"):
        ThresholdLearningParams(xi=-0.1)


@pytest.mark.parametrize("backend", ["grid", "continuous"])
def test_scenario_b_runs_with_learned_thresholds_on_both_backends(backend, capsys):
    argv = ["run", "worlds/scenario_b.toml", "--algorithm", "threshold_learning", "--backend",
            backend, "--runs", "1", "--steps", "150", "--record-every", "50", "--json"]  # fmt: skip
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["algorithm"] == "threshold_learning" and out["backend"] == backend
    assert len(out["series"]["tau"]) == 4 and "switches" in out and "theta_P_mean" in out
    if backend == "continuous":
        assert out["config"]["backend_defaults"] == {"threshold_learning.home_by": "beacon"}


# -- the comparison study ------------------------------------------------------------------


def test_the_study_pairs_the_algorithms_by_seed_and_covers_both_backends():
    from epuck_swarm.analysis.division_of_labour import FIVE, designs

    from epuck_swarm.design import load_design

    for study, design in designs():
        runs = list(design.runs_of())
        by_alg: dict[str, list] = {}
        for r in runs:
            s = r.config.spec()
            by_alg.setdefault(s.algorithm, []).append((s.backend, r.seed, s.tau))
        if study == "calibration":  # the design file as it is: the runs of a plain sweep
            plain = load_design("designs/calibration.toml")
            assert {r.run_id for r in runs} == {r.run_id for r in plain.runs_of()}
        else:
            seeds = {a: sorted(v) for a, v in by_alg.items()}
            assert len({tuple(v) for v in seeds.values()}) == 1, study  # the same seeds
        if study in ("calibration", "crossval", "scenario_b") or study.startswith("density"):
            assert sorted(by_alg) == sorted(FIVE), study
    backends = {s: {r.config.spec().backend for r in d.runs_of()} for s, d in designs()}
    assert backends["scenario_b"] == backends["crossval"] == {"grid", "continuous"}


def test_the_study_tables_on_a_small_real_sweep(tmp_path):
    from epuck_swarm.analysis.division_of_labour import allocation, finals, flexibilities, rankings
    from epuck_swarm.analysis.frame import tidy

    from epuck_swarm.design import parse_design
    from epuck_swarm.sweep import design_rows, run_sweep

    design = parse_design(
        {"runs": 2, "steps": 1200, "record_every": 200, "seed": 5, "same_seeds": ["algorithm"],
         "factors": {"algorithm": ["honey_bee", "threshold"], "backend": ["grid"], "size": [16],
                     "density": [0.3], "ratio": [0.5], "distribution": ["uniform", "clustered"],
                     "tau": [0.8], "swarm_density": [0.5]}},
        where="test",
    )  # fmt: skip
    run_sweep(design, tmp_path, workers=1)
    df = tidy(design_rows(design, tmp_path)[0])
    assert len(df) == 8
    assert list(finals(df)["algorithm"]) == ["honey_bee", "threshold"]
    ranks = rankings(df)
    assert (
        set(ranks["algorithm"]) == {"honey_bee", "threshold"} and (ranks["comparisons"] == 2).all()
    )
    assert "F_ε" in flexibilities(df).columns
    tau = allocation(df).set_index("algorithm")
    for alg, sub in df.groupby("algorithm"):
        mean = np.mean([list(s) for s in sub["series.tau"]], axis=0)
        assert tau.loc[alg, "τ(200)"] == pytest.approx(mean[1]) and tau.loc[
            alg, "τ(end)"
        ] == pytest.approx(mean[-1])
        assert tau.loc[alg, "min τ (t)"] == f"{mean.min():.2f} ({200 * mean.argmin():.0f})"
