"""A fourth algorithm added by one file: docs/controllers.md's caller, run on both backends."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from epuck_swarm import registry
from epuck_swarm.checks import check_controller
from epuck_swarm.contract import Action
from epuck_swarm.errors import ConfigError
from epuck_swarm.faults import FaultInjector
from epuck_swarm.runspec import RunSpec
from epuck_swarm.trial import Trial
from tests.docblocks import saved_file

DOC = Path(__file__).resolve().parent.parent / "docs" / "controllers.md"
SMALL = dict(size=14, density=0.3, swarm_density=0.6, steps=120, record_every=40)


def doc_code() -> str:
    """The caller's module, as docs/controllers.md asks the reader to save it."""
    return saved_file(DOC, "caller.py")


@pytest.fixture(scope="module")
def caller(tmp_path_factory):
    """The caller registered from a file holding the documentation's code, then removed."""
    path = tmp_path_factory.mktemp("fourth") / "caller.py"
    path.write_text(doc_code())
    spec = registry.load_file(path)
    yield spec
    registry.unregister(spec.name)
    sys.modules.pop("caller", None)


def test_registered_by_name_with_its_declarations(caller):
    assert caller.name == "caller" and "caller" in registry.names()
    assert registry.get("caller") is caller
    assert caller.states == ("explore", "follow", "approach", "home")
    assert caller.message_type.__name__ == "Call" and caller.recruitment is None


@pytest.mark.parametrize("backend", ["grid", "continuous"])
def test_runs_on_both_backends_and_reports_its_measures(caller, backend):
    spec = RunSpec(
        algorithm="caller", backend=backend, **SMALL, params={"caller": {"follow_steps": 3}}
    )
    trial = Trial.build(spec, 2)
    sent = []
    heard = []

    class Watch:
        def start(self, trial):
            pass

        def after_step(self, trial):
            sent.extend(a.broadcast for a in trial.actions if a.broadcast is not None)

        def finish(self, trial):
            pass

    trial.observers.append(Watch())
    real_sense = trial.backend.sense

    def sense():
        out = real_sense()
        heard.extend(m for p in out if p is not None for m in p.messages)
        return out

    trial.backend.sense = sense
    result = trial.run()
    assert all(isinstance(a, Action) for a in trial.actions)
    assert result.config["caller"]["follow_steps"] == 3
    assert result.measures["calls"] == len(sent) > 0
    assert all(isinstance(m, caller.message_type) for m in sent)
    assert heard and all(isinstance(m.payload, caller.message_type) for m in heard)
    shares = {k[len("state:") :] for k in result.series if k.startswith("state:")}
    assert shares <= set(caller.states)
    assert result.series["role:forager"][-1] == 1.0
    assert "t_wait" not in result.series  # no recruitment declared: no time budgets


def test_its_fault_hook_and_destroy_targets(caller):
    spec = RunSpec(
        algorithm="caller",
        backend="grid",
        **SMALL,
        params={"faults": {"faulty_scout_fraction": 1.0}},
    )
    trial = Trial.build(spec, 2)
    result = trial.run()
    assert result.config["fault_log"]["faulty_scout_count"] == trial.backend.n_robots
    assert result.measures["calls"] == 0  # every robot mute
    assert any(isinstance(o, FaultInjector) for o in trial.observers)


def test_its_parameters_are_validated(caller):
    with pytest.raises(ConfigError, match="caller.follow_steps"):
        RunSpec(algorithm="caller", params={"caller": {"follow_steps": 0}})
    with pytest.raises(ConfigError, match="caller.walk_max_length"):
        RunSpec(algorithm="caller", params={"caller": {"walk_max_length": float("nan")}})


def test_a_file_without_a_spec_is_refused(tmp_path):
    empty = tmp_path / "nothing.py"
    empty.write_text('"""No controller here."""\n')
    with pytest.raises(ConfigError, match="defines no"):
        registry.load_file(empty)
    assert "nothing" not in registry.names() and "nothing" not in sys.modules


@pytest.mark.parametrize("backend", ["grid", "continuous"])
def test_it_passes_the_controller_suite(caller, backend):
    """The checks test_conformance.py runs over registry.names(), on the new algorithm."""
    check_controller(caller, backends=[backend], checks=["acts", "deterministic", "checkpoint"])
    if backend == "grid":
        check_controller(caller, checks=["parameters"])


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["grid", "continuous"])
def test_its_checkpoints_resume_the_same_run(caller, backend, tmp_path, capsys):
    """A file controller's types and handlers are its own run's to checkpoint."""
    import json

    from epuck_swarm.cli import main

    path = registry.origin("caller").file
    flags = ["--backend", backend, "--size", "14", "--steps", "60", "--json"]
    assert main(["run", "--controller", path, *flags, "--checkpoint-every", "20",
                 "--checkpoint", str(tmp_path)]) == 0  # fmt: skip
    whole = json.loads(capsys.readouterr().out)
    assert main(["run", "--resume", str(tmp_path / "step_40.ckpt"), "--json"]) == 0
    resumed = json.loads(capsys.readouterr().out)
    for key in ("E_P", "E_NP", "calls", "stuck_share"):
        assert resumed["runs"][0][key] == whole["runs"][0][key], key
    assert resumed["config"]["controller_origin"] == whole["config"]["controller_origin"]
