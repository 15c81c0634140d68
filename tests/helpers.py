"""Small real worlds built by hand for backend tests, and the rule for optional tools."""

from __future__ import annotations

import importlib
import os
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from epuck_swarm.config import Engine
from epuck_swarm.world import World, nest_layout


def hand_world(size: int, items: dict[tuple[int, int], int] | None = None) -> World:
    """A world of ``size`` with items only where given ({(x, y): kind})."""
    sinks, start = nest_layout(size)
    grid = np.zeros((size, size), dtype=np.int8)
    for (x, y), k in (items or {}).items():
        grid[x, y] = k
    return World(items=grid, sinks=sinks, start_cells=start)


def place(backend, i: int, x: float, y: float, theta: float) -> None:
    """Put robot i at (x, y) cells with heading theta, resetting its odometry there."""
    backend.place_robot(i, x, y, theta)


def engine(**physics) -> Engine:
    """An Engine with some physics fields changed."""
    from epuck_swarm.config import engine_with

    return engine_with({"physics": physics} if physics else {})


#: Set to 1 (``.ci/run`` does) and a missing optional tool fails its tests instead of skipping.
REQUIRE_ALL = "EPUCK_SWARM_REQUIRE_ALL"

#: How to get each optional tool the tests use.
INSTALL = {
    "rerun": "pip install -e '.[viz]'",
    "selenium": "pip install -e '.[test]'",
    "imageio": "pip install -e '.[test]'",
    "imageio_ffmpeg": "pip install -e '.[test]'",
    "distributed": "pip install -e '.[dist]'",
    "dask": "pip install -e '.[dist]'",
    "epuck-swarm": "pip install -e .",
    "optuna": "pip install -e '.[tune]'",
    "pettingzoo": "pip install -e '.[learn]'",
    "gymnasium": "pip install -e '.[learn]'",
    "cmaes": "pip install -e '.[learn]'",
    "unifr_api_epuck": "pip install -e '.[webots]'",
    "torch": "pip install -e '.[unifr]'",
    "torchvision": "pip install -e '.[unifr]'",
    "cv2": "pip install -e '.[unifr]'",
    "levy_forager": "pip install ./examples/controller-package",
    "chromium": "apt-get install chromium chromium-driver",
    "chromedriver": "apt-get install chromium chromium-driver",
}


def require(tool: str, path: str | os.PathLike | None = None) -> ModuleType | Path:
    """An optional tool a test needs: a Python module, or a program (at ``path``).

    The one rule for optional tools: a missing one skips the test with the reason and the
    install command, unless ``EPUCK_SWARM_REQUIRE_ALL=1`` (``.ci/run`` sets it), where it
    fails the test, so that CI never passes by skipping. Callable in a test, a fixture or
    at a test module's top level (which skips the whole module).

    Args:
        tool: a module name (``"rerun"``), or a program's name when ``path`` is given.
        path: the program's executable file.

    Returns:
        The imported module, or the program's path.
    """
    if path is not None:
        if os.access(path, os.X_OK) and Path(path).is_file():
            return Path(path)
        reason = f"{tool} is missing (no executable {path})"
    else:
        try:
            return importlib.import_module(tool)
        except ImportError as e:
            reason = f"the Python package {tool} is missing ({e})"
    reason += f": {INSTALL.get(tool, 'install it')}"
    if os.environ.get(REQUIRE_ALL) == "1":
        pytest.fail(f"{reason}; {REQUIRE_ALL}=1 requires every optional tool", pytrace=False)
    pytest.skip(reason, allow_module_level=True)
