"""Behaviour held bit for bit: every case's trace against the hashes recorded at fcdb337.

``tests/trace_hashes.py`` defines the cases and the trace (every robot's pose after every
step, the series, the finals). The fixture ``tests/data/trace_hashes.json`` was written by
running that same script on a worktree of the commit its header names. A case whose
behaviour changed on purpose is regenerated alone, with the reason in the fixture's
``changed`` table; nothing else may move.

To see where a case departs: ``python tests/trace_hashes.py --only NAME --steps`` here and
on the old worktree, and compare the per-step digests.
"""

import json

import pytest

from epuck_swarm import catalogue, registry
from epuck_swarm.backends import BACKENDS
from tests.trace_hashes import CASES, FIXTURE, run_case

RECORDED = json.loads(FIXTURE.read_text())
#: Two cheap cases (one per backend, both checkpointing) run in the fast lane.
FAST = ("grid-honey_bee-checkpoint", "cont-desert_ant-checkpoint")


def _check(name: str, per_robot: bool = False) -> None:
    case = next(c for c in CASES if c.name == name)
    want = RECORDED["cases"][name]
    got = run_case(case, per_robot=per_robot)
    differ = [part for part in ("poses", "series", "finals") if got[part] != want[part]]
    path = "per-robot" if per_robot else "default"
    assert not differ, (
        f"{name} ({path} path): the {', '.join(differ)} changed against {RECORDED['commit']}"
    )


@pytest.mark.parametrize("name", FAST)
def test_trace_unchanged_fast(name):
    _check(name)


@pytest.mark.slow
@pytest.mark.parametrize("name", [c.name for c in CASES if c.name not in FAST])
def test_trace_unchanged(name):
    _check(name)


@pytest.mark.slow
@pytest.mark.parametrize("name", [c.name for c in CASES])
def test_trace_unchanged_on_the_per_robot_path(name):
    """The per-robot controllers, which a swarm program's run must equal, are unchanged too."""
    _check(name, per_robot=True)


def test_fixture_has_every_case_and_no_other():
    assert sorted(RECORDED["cases"]) == sorted(c.name for c in CASES)
    for name, why in RECORDED.get("changed", {}).items():
        assert name in RECORDED["cases"] and why.get("reason"), name


def test_cases_cover_every_algorithm_backend_and_distribution():
    ran = {(c.spec["algorithm"], c.spec["backend"]) for c in CASES}
    for spec in registry.specs():
        if spec.name not in catalogue.CONTROLLERS:
            continue  # a test's registered controller
        for backend in BACKENDS:
            if spec.runs_on(backend):
                assert (spec.name, backend) in ran, f"no trace case runs {spec.name} on {backend}"
    for backend in BACKENDS:
        seen = {
            c.spec.get("distribution", "uniform") for c in CASES if c.spec["backend"] == backend
        }
        assert seen >= set(catalogue.GENERATORS), backend
    params = [c.spec.get("params", {}) for c in CASES]
    assert any(p.get("faults", {}).get("destroy_fraction") for p in params)
    assert any(p.get("faults", {}).get("faulty_scout_fraction") for p in params)
    assert any(p.get("physics", {}).get("odometry_noise") for p in params)
    assert any(p.get("sensors", {}).get("proximity_noise") for p in params)
    assert any(c.checkpoint_every for c in CASES)
