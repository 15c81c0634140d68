"""Controllers from outside the package: files, module paths, installed entry points.

The registry is the one place that finds them; these tests load real files and real
distribution metadata (a ``.dist-info`` folder on ``sys.path``, as pip writes one), and hold
the registry to its promises: a result names the code that made it, a changed file is
refused, a name declared twice is one line.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from epuck_swarm import registry
from epuck_swarm.cli import main
from epuck_swarm.errors import ConfigError
from epuck_swarm.plan import resolve
from epuck_swarm.runspec import RunSpec

#: A controller file: every robot turns on the spot at its wheel speeds (continuous only).
SPINNER = '''
"""Spins: the left and right wheels at fixed speeds."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

from epuck_swarm.contract import wheels
from epuck_swarm.registry import ControllerSpec
from epuck_swarm.validation import between, check

NAME = "{name}"


@dataclass(frozen=True)
class SpinnerParams:
    """The wheel speeds.

    Attributes:
        left: the left wheel's speed (rad/s).
        right: the right wheel's speed (rad/s).
        label: a name for the run, or none.
    """

    left: Annotated[float, between(-6.29, 6.29, unit="rad/s")] = 2.0
    right: Annotated[float, between(-6.29, 6.29, unit="rad/s")] = -1.0
    label: str | None = None

    def __post_init__(self):
        {check}


class Spinner:
    state, role = "spin", "spinner"
    CHECKPOINT_STATE = ()  # its wheels are its parameters: nothing changes as it runs

    def __init__(self, params, kind):
        self.params, self.item_type = params, kind

    def act(self, p):
        return wheels(self.params.left, self.params.right)


def build_swarm(params, item_types, rngs):
    return [Spinner(params, k) for k in item_types]


SPEC = ControllerSpec(
    NAME, SpinnerParams, build_swarm, states=("spin",), roles=("spinner",),
    backends=("continuous",),
)
'''


def spinner_file(folder: Path, name: str = "spinner", checked: bool = True) -> Path:
    """A spinner controller file in ``folder`` (``checked``: it validates its parameters)."""
    path = folder / f"{name}.py"
    path.write_text(
        SPINNER.format(name=name, check="check(self, NAME)" if checked else "pass"),
        encoding="utf-8",
    )
    return path


@pytest.fixture
def forget():
    """Names to unregister (and module names to drop) after the test."""
    names: list[str] = []
    yield names
    for n in names:
        registry.unregister(n)
        sys.modules.pop(n, None)


def test_a_file_controller_is_found_by_its_path_and_records_its_hash(tmp_path, forget):
    path = spinner_file(tmp_path)
    forget.append("spinner")
    spec = RunSpec(controller=str(path), size=12, steps=5)
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    assert (spec.algorithm, spec.controller, spec.controller_sha256) == (
        "spinner",
        str(path.resolve()),
        digest,
    )
    origin = resolve(spec, 0).record()["controller_origin"]
    assert origin == {
        "kind": "file",
        "source": str(path.resolve()),
        "file": str(path.resolve()),
        "sha256": digest,
        "package": None,
    }
    # a spec naming it by name afterwards carries the same source (a worker loads it from it)
    again = RunSpec(algorithm="spinner", size=12, steps=5)
    assert (again.controller, again.controller_sha256) == (spec.controller, digest)


def test_a_changed_file_is_refused_where_it_was_planned_with_another_hash(tmp_path, forget):
    path = spinner_file(tmp_path)
    forget.append("spinner")
    planned = RunSpec(controller=str(path), size=12, steps=5)
    path.write_text(path.read_text().replace("= 2.0", "= 3.0"))
    registry.unregister("spinner")  # as a fresh worker process: nothing loaded yet
    with pytest.raises(ConfigError, match="changed since the run was planned"):
        RunSpec(controller=planned.controller, controller_sha256=planned.controller_sha256)
    # without a planned hash it is the new code, loaded again
    assert RunSpec(controller=str(path)).controller_params().left == 3.0


def test_a_fresh_process_refuses_a_changed_file(tmp_path):
    path = spinner_file(tmp_path)
    code = (
        "import sys; from epuck_swarm.runspec import RunSpec\n"
        "try:\n"
        "    RunSpec(controller=sys.argv[1], controller_sha256=sys.argv[2])\n"
        "except Exception as e:\n"
        "    print(type(e).__name__, e)\n"
        "else:\n"
        "    print('ok')\n"
    )
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    run = [sys.executable, "-c", code, str(path), digest]
    assert subprocess.run(run, capture_output=True, text=True).stdout.strip() == "ok"
    path.write_text(path.read_text() + "\n# edited\n")
    out = subprocess.run(run, capture_output=True, text=True).stdout.strip()
    assert out.startswith("LoadError") and "changed since the run was planned" in out


def test_a_name_clashing_with_a_built_in_is_one_line(tmp_path, capsys):
    path = spinner_file(tmp_path, "naive_again")
    path.write_text(path.read_text().replace('NAME = "naive_again"', 'NAME = "naive"'))
    with pytest.raises(registry.NameClash, match="declared twice, by the built-in controller"):
        registry.load_file(path)
    assert registry.origin("naive").kind == "built-in"
    assert main(["run", "--controller", str(path), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "'naive' is declared twice" in err


def test_two_files_of_one_name_clash(tmp_path, forget):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    forget.append("spinner")
    registry.load_file(spinner_file(tmp_path / "a"))
    with pytest.raises(registry.NameClash, match="by the file .*a/spinner.py and by the file"):
        registry.load_file(spinner_file(tmp_path / "b"))


def test_a_broken_file_is_one_line_naming_its_line(tmp_path, capsys):
    bad = tmp_path / "broken.py"
    bad.write_text("x = 1\nraise RuntimeError('no robots today')\n")
    assert main(["run", "--controller", str(bad), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "RuntimeError: no robots today (line 2)" in err and "broken" not in sys.modules
    assert main(["run", "--controller", str(tmp_path / "missing.py"), "--quiet"]) == 2
    assert "no such Python file" in capsys.readouterr().err


def test_a_module_path_names_a_controller(tmp_path, monkeypatch, forget):
    package = tmp_path / "mylab"
    package.mkdir()
    (package / "__init__.py").write_text("")
    spinner_file(package, "spin_mod")
    monkeypatch.syspath_prepend(str(tmp_path))
    forget.append("spin_mod")
    spec = RunSpec(controller="mylab.spin_mod:SPEC")
    assert spec.algorithm == "spin_mod" and spec.controller == "mylab.spin_mod:SPEC"
    origin = registry.origin("spin_mod")
    assert origin.kind == "module" and origin.file == str(package / "spin_mod.py")
    with pytest.raises(ConfigError, match="has no attribute NOPE"):
        RunSpec(controller="mylab.spin_mod:NOPE")


def fake_distribution(site: Path, name: str, entry_points: dict[str, str]) -> None:
    """A package's installed metadata, as pip writes it (``.dist-info``), on ``site``."""
    info = site / f"{name.replace('-', '_')}-0.3.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.3\n")
    lines = [f"{k} = {v}" for k, v in entry_points.items()]
    (info / "entry_points.txt").write_text("[epuck_swarm.controllers]\n" + "\n".join(lines) + "\n")


@pytest.fixture
def site(tmp_path, monkeypatch):
    """A folder on sys.path whose packages' entry points the registry reads afresh."""
    folder = tmp_path / "site"
    folder.mkdir()
    monkeypatch.syspath_prepend(str(folder))
    registry.refresh()
    yield folder
    monkeypatch.undo()
    registry.refresh()


def test_an_entry_point_is_found_by_name(site, forget):
    spinner_file(site, "twirl_impl")
    text = (site / "twirl_impl.py").read_text().replace('NAME = "twirl_impl"', 'NAME = "twirl"')
    (site / "twirl_impl.py").write_text(text)
    fake_distribution(site, "twirl-lab", {"twirl": "twirl_impl:SPEC"})
    registry.refresh()
    forget.extend(["twirl", "twirl_impl"])
    assert "twirl" in registry.names() and "twirl_impl" not in sys.modules  # names import none
    spec = RunSpec(algorithm="twirl", size=12, steps=5)
    assert spec.controller is None  # installed: every process finds it by its name
    origin = resolve(spec, 0).record()["controller_origin"]
    assert origin["kind"] == "plugin" and origin["package"] == "twirl-lab 0.3"
    assert origin["source"] == "twirl_impl:SPEC" and origin["file"] == str(site / "twirl_impl.py")
    assert origin["sha256"] == hashlib.sha256((site / "twirl_impl.py").read_bytes()).hexdigest()


def test_a_plugin_clashing_with_a_built_in_or_another_plugin_is_one_line(site, capsys):
    fake_distribution(site, "copycat", {"naive": "copycat:SPEC", "twin": "copycat:SPEC"})
    fake_distribution(site, "other-twin", {"twin": "other:SPEC"})
    registry.refresh()
    with pytest.raises(registry.NameClash, match="the built-in controller and by the plugin"):
        registry.get("naive")
    assert main(["controllers"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "'naive' is declared twice" in err
    assert [str(c).split("'")[1] for c in registry.clashes()] == ["naive", "twin"]
    assert main(["run", "--algorithm", "twin", "--quiet"]) == 2
    assert "by the plugin copycat:SPEC (copycat 0.3) and by the plugin other:SPEC" in (
        capsys.readouterr().err
    )


def test_a_plugin_that_fails_to_import_is_one_line(site, capsys):
    (site / "sad.py").write_text("import no_such_module_anywhere\n")
    fake_distribution(site, "sad-lab", {"sad": "sad:SPEC"})
    registry.refresh()
    assert main(["run", "--algorithm", "sad", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "ModuleNotFoundError" in err and "sad-lab 0.3" in err


def test_the_listing_gives_every_parameter_from_its_declaration(tmp_path, capsys, forget):
    path = spinner_file(tmp_path)
    forget.append("spinner")
    assert main(["controllers", "--json", "--controller", str(path)]) == 0
    listing = {c["name"]: c for c in json.loads(capsys.readouterr().out)["controllers"]}
    assert set(registry.names()) <= set(listing)
    spin = listing["spinner"]
    assert spin["origin"]["kind"] == "file" and spin["backends"] == ["continuous"]
    left, right, label = spin["parameters"]
    assert left == {
        "name": "left",
        "type": "float",
        "default": 2.0,
        "unit": "rad/s",
        "allowed": "a number of rad/s in [-6.29, 6.29]",
        "optional": False,
        "range": {"low": -6.29, "high": 6.29, "low_open": False, "high_open": False, "odd": False},
        "doc": "the left wheel's speed (rad/s).",
    }
    assert (label["type"], label["default"], label["optional"]) == ("str", None, True)
    honey = {p["name"]: p for p in listing["honey_bee"]["parameters"]}
    assert honey["quality_model"]["choices"] == ["front", "linear"]
    assert honey["t_wait"]["unit"] == "steps" and honey["t_wait"]["range"]["low"] == 1
    assert listing["naive"]["origin"]["kind"] == "built-in"
    assert main(["controllers", "naive"]) == 0
    text = capsys.readouterr().out
    assert text.startswith("naive  [built-in") and "t_load = 15 steps" in text


def test_the_flag_and_a_name_together_are_refused(tmp_path, capsys, forget):
    path = spinner_file(tmp_path)
    forget.append("spinner")
    assert main(["run", "--controller", str(path), "--algorithm", "naive", "--quiet"]) == 2
    assert "--algorithm: 'naive' is not allowed; allowed: nothing with --controller" in (
        capsys.readouterr().err
    )


def test_a_scenario_file_names_its_controller_relative_to_itself(tmp_path, forget):
    from epuck_swarm.worlds.scenario import load_scenario

    spinner_file(tmp_path)
    forget.append("spinner")
    scenario = tmp_path / "spin.toml"
    scenario.write_text(
        textwrap.dedent(
            """
            controller = "spinner.py"
            size = 12
            steps = 30
            [params.spinner]
            left = -6.29
            """
        )
    )
    spec = RunSpec(**load_scenario(scenario).spec)
    assert spec.algorithm == "spinner" and spec.controller_params().left == -6.29


def test_a_notebook_spec_runs_and_a_redefined_one_replaces_it(forget):
    from epuck_swarm.controllers.naive import SPEC as NAIVE

    import epuck_swarm as es

    forget.append("mine")
    first = dataclasses.replace(NAIVE, name="mine")
    assert es.run(controller=first, backend="grid", size=12, steps=20).config["algorithm"] == "mine"
    again = dataclasses.replace(NAIVE, name="mine", roles=("forager", "spare"))
    es.run(controller=again, backend="grid", size=12, steps=20)
    assert registry.get("mine") is again and registry.origin("mine").kind == "registered"
    with pytest.raises(registry.NameClash, match="'naive' is declared twice"):
        es.run(controller=dataclasses.replace(NAIVE, roles=("x",)), backend="grid", steps=5)
