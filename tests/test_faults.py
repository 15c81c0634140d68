"""Fault injection: destroyed robots, faulty scouts, noise as factors, recorded in results."""

import json

import pytest
from epuck_swarm.controllers.honey_bee import HoneyBee, HoneyBeeParams, Role

from epuck_swarm.cli import main
from epuck_swarm.contract import Kind
from epuck_swarm.design import parse_design
from epuck_swarm.errors import ConfigError
from epuck_swarm.faults import Destroyed, FaultInjector, Faults
from epuck_swarm.runspec import RunSpec
from epuck_swarm.stress import overlap
from epuck_swarm.testing import perceive, rng
from epuck_swarm.trial import Trial

SMALL = dict(size=14, density=0.3, swarm_density=0.6, steps=200, record_every=50)


@pytest.mark.parametrize(
    "faults",
    [
        {"destroy_fraction": 1.5},
        {"destroy_fraction": "lots"},
        {"destroy_step": -1},
        {"destroy_target": "queen"},
        {"faulty_scout_fraction": -0.1},
        {"broken": 1},
        {"destroy_fraction": 0.2, "destroy_step": 200},  # never reached in 200 steps
    ],
)
def test_bad_faults_are_config_errors(faults):
    with pytest.raises(ConfigError):
        RunSpec(**SMALL, params={"faults": faults})


def test_faults_recorded_in_resolved_config_and_off_by_default():
    assert RunSpec().resolved()["faults"] == {
        "destroy_fraction": 0.0,
        "destroy_step": 5000,
        "destroy_target": "any",
        "faulty_scout_fraction": 0.0,
    }
    trial = Trial.build(RunSpec(**SMALL), 0)
    assert not any(isinstance(o, FaultInjector) for o in trial.observers)


def test_design_keeps_fault_factors_for_every_algorithm():
    d = parse_design(
        {
            "runs": 1,
            "steps": 50,
            "factors": {
                "algorithm": ["naive", "honey_bee"],
                "param.faults.destroy_fraction": [0.0, 0.3],
                "param.faults.destroy_step": [10],
            },
        }
    )
    d.check()
    configs = d.configurations()
    assert len(configs) == 4
    assert all(c.spec().faults().destroy_step == 10 for c in configs)
    assert {c.spec().faults().destroy_fraction for c in configs} == {0.0, 0.3}


def _carrying_trial(backend: str, seed: int = 1) -> Trial:
    spec = RunSpec(algorithm="naive", backend=backend, **SMALL)
    trial = Trial.build(spec, seed)
    for _ in range(200):
        trial.step()
        if (trial.backend.carried() != 0).sum() >= 2:
            return trial
    raise AssertionError("nobody picked anything up")


@pytest.mark.parametrize("backend", ["continuous", "grid"])
def test_destroyed_robot_returns_its_item_and_never_moves(backend):
    trial = _carrying_trial(backend)
    b = trial.backend
    ids = [int(i) for i in (b.carried() != 0).nonzero()[0][:2]]
    carried_before = sum(b.ledger.carried.values())
    world_before = sum(b.world_counts().values())
    trial.disable(ids)
    b.ledger.check(b.world_counts())
    returned = carried_before - sum(b.ledger.carried.values())
    assert returned == sum(b.world_counts().values()) - world_before == 2
    assert all(isinstance(trial.controllers[i], Destroyed) for i in ids)
    perceptions = b.sense()
    assert all(perceptions[i] is None for i in ids)
    assert sum(p is None for p in perceptions) == 2
    where = b.poses()[ids, :2].copy()
    for _ in range(20):
        trial.step()
        b.ledger.check(b.world_counts())
    moved = abs(b.poses()[ids, :2] - where).max()
    # 20 steps are 20 cells of driving; a braked wreck is only nudged by robots pushing it.
    assert moved < (0.5 if backend == "continuous" else 1e-12)
    if backend == "continuous":
        assert overlap(b)[0] < 0.05
    else:
        occ = b.occupancy()
        assert (occ == Kind.ROBOT).sum() == b.n_robots  # one object per cell, wrecks too


@pytest.mark.parametrize("backend", ["continuous", "grid"])
def test_destroy_fraction_through_the_cli(backend, capsys):
    code = main(
        [
            "run",
            "--algorithm",
            "honey_bee",
            "--backend",
            backend,
            "--size",
            "14",
            "--density",
            "0.3",
            "--swarm-density",
            "0.6",
            "--steps",
            "60",
            "--seed",
            "2",
            "--param",
            "faults.destroy_fraction=0.5",
            "--param",
            "faults.destroy_step=30",
            "--param",
            "faults.destroy_target=any",
            "--json",
            "--quiet",
        ]
    )
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    cfg = out["config"]
    assert cfg["faults"]["destroy_fraction"] == 0.5
    log = cfg["fault_log"]
    assert log["destroyed_count"] == len(log["destroyed"]) == 4
    assert out["runs"][0]["n_robots"] == 8


def test_destroy_target_item_type_and_fault_draws_are_seeded():
    spec = RunSpec(
        algorithm="naive",
        backend="grid",
        **SMALL,
        params={"faults": {"destroy_fraction": 0.25, "destroy_step": 5, "destroy_target": "NP"}},
    )
    a, b = Trial.build(spec, 4), Trial.build(spec, 4)
    a.run()
    b.run()
    ia = next(o for o in a.observers if isinstance(o, FaultInjector))
    ib = next(o for o in b.observers if isinstance(o, FaultInjector))
    assert ia.destroyed == ib.destroyed and len(ia.destroyed) == 2
    assert all(c.was.item_type == Kind.NP for c in (a.controllers[i] for i in ia.destroyed))


def test_faulty_scout_measures_quality_one_and_dances_it():
    robot = HoneyBee(HoneyBeeParams(), rng(0), Kind.P, Role.SCOUT)
    robot.faulty_quality = 1.0
    robot.act(perceive(loadable=[Kind.P]))  # explore sees nothing; load grips what is in reach
    robot._state, robot._steps = robot._state.__class__.LOAD, 0
    robot.act(perceive(loadable=[Kind.P]))
    assert robot.quality == 1.0 and robot.site is not None


def test_faulty_scouts_chosen_only_among_honey_bees():
    for algorithm, expected in (("honey_bee", 4), ("naive", 0)):
        spec = RunSpec(
            algorithm=algorithm,
            backend="grid",
            **SMALL,
            params={"faults": {"faulty_scout_fraction": 0.5}},
        )
        for per_robot in (False, True):
            trial = Trial.build(spec, 0, per_robot=per_robot)
            result = trial.run()
            assert result.config["fault_log"]["faulty_scout_count"] == expected
            if algorithm != "honey_bee":
                continue
            if per_robot:
                faulty = [c for c in trial.controllers if c.faulty_quality == 1.0]
                assert len(faulty) == expected
            else:
                assert trial.program is not None
                assert int(trial.program.faulty.sum()) == expected


def test_faults_dataclass_defaults_are_inactive():
    assert not Faults().active and Faults(destroy_fraction=0.1).active


def test_grid_odometry_noise_makes_path_integration_drift():
    def positions(sigma):
        spec = RunSpec(
            algorithm="naive",
            backend="grid",
            **SMALL,
            params={"physics": {"odometry_noise": sigma}},
        )
        trial = Trial.build(spec, 3)
        true_start = trial.backend.cells().copy()
        for _ in range(40):
            trial.step()
        pi = [p.position for p in trial.backend.sense()]
        true = (trial.backend.cells() - true_start).tolist()
        return pi, true, trial.backend.poses()

    exact, true0, _ = positions(0.0)
    noisy, true1, _ = positions(0.2)
    assert [tuple(map(float, t)) for t in true0] == exact
    assert [tuple(map(float, t)) for t in true1] != noisy  # the estimate drifted
