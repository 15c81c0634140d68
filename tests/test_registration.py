"""Registration without a cycle: every module of controllers/ and worlds/ is in the catalogue."""

from __future__ import annotations

import importlib
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

from epuck_swarm import catalogue, controllers, loading, registry, worlds
from epuck_swarm.registry import ControllerSpec

ROOT = Path(__file__).resolve().parent.parent


def _modules(package) -> list[str]:
    return [f"{package.__name__}.{m.name}" for m in pkgutil.iter_modules(package.__path__)]


def test_every_controller_module_is_registered():
    """VMAS's test_all_scenarios_included: a module with a ``SPEC`` must be in the catalogue."""
    defining = {}
    for name in _modules(controllers):
        spec = getattr(importlib.import_module(name), "SPEC", None)
        if isinstance(spec, ControllerSpec):
            defining[spec.name] = name
    assert defining == catalogue.CONTROLLERS
    for name, module in catalogue.CONTROLLERS.items():
        assert registry.get(name) is importlib.import_module(module).SPEC


def test_every_world_generator_module_is_registered():
    for name in _modules(worlds):
        importlib.import_module(name)  # a generator module not listed would register here
    found = {name: fn.__module__ for name, fn in worlds.GENERATORS.items()}
    assert found == catalogue.GENERATORS


def _fresh(code: str) -> str:
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT
    )
    return out.stdout.strip()


@pytest.mark.slow
def test_the_registry_imports_no_controller_and_a_controller_imports_alone():
    code = (
        "import sys; from epuck_swarm import registry, trial, recorder, faults, loading; "
        "names = registry.names(); "
        "plugins = {e.module for e in loading.entry_points()}; "
        "print(names, any(m.startswith('epuck_swarm.controllers.') or m in plugins "
        "for m in sys.modules))"
    )
    plugins = sorted({e.name for e in loading.entry_points()})
    assert _fresh(code) == f"{sorted({*catalogue.CONTROLLERS, *plugins})} False"
    # each controller module imports first, on its own (no cycle through the registry)
    for module in catalogue.CONTROLLERS.values():
        assert _fresh(f"import {module} as m; print(m.SPEC.name)") in catalogue.CONTROLLERS


def test_get_imports_only_the_asked_module():
    code = (
        "import sys; from epuck_swarm import registry; registry.get('naive'); "
        "print(sorted(m for m in sys.modules if m.startswith('epuck_swarm.controllers.')))"
    )
    assert "epuck_swarm.controllers.honey_bee" not in _fresh(code)


def test_backend_defaults_must_name_a_backend_and_fields_of_the_params():
    import pytest
    from epuck_swarm.controllers.naive import NaiveParams, build_swarm

    ControllerSpec("ok", NaiveParams, build_swarm, backend_defaults={"continuous": {"t_load": 30}})
    with pytest.raises(TypeError, match="backend 'gird'"):
        ControllerSpec("typo", NaiveParams, build_swarm, backend_defaults={"gird": {"t_load": 30}})
    with pytest.raises(TypeError, match="t_lode"):
        ControllerSpec("typo", NaiveParams, build_swarm, backend_defaults={"grid": {"t_lode": 30}})
