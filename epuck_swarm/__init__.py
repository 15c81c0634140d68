"""epuck-swarm: prioritized foraging by e-puck swarms, in continuous physics and on the grid.

The Python API (docs/python-api.md) is reached from here by name, imported on first use so
that ``import epuck_swarm`` stays cheap::

    import epuck_swarm as es

    result = es.run(algorithm="honey_bee", size=20, steps=200, seed=1)
    result.finals["E_P"], result.series.tail()
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

#: Public name -> the module that defines it (imported the first time it is asked for).
API = {
    "run": "epuck_swarm.api",
    "start": "epuck_swarm.api",
    "spec": "epuck_swarm.api",
    "run_sweep": "epuck_swarm.api",
    "RunResult": "epuck_swarm.api",
    "RunSpec": "epuck_swarm.runspec",
    "Trial": "epuck_swarm.trial",
    "read_results": "epuck_swarm.results",
    "load_design": "epuck_swarm.design",
    "ControllerSpec": "epuck_swarm.registry",
    "check_controller": "epuck_swarm.checks",
}

__all__ = ["__version__", *API]


def __getattr__(name: str) -> Any:
    module = API.get(name)
    if module is None:
        raise AttributeError(f"module 'epuck_swarm' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(API))


# Where numba caches the engine's kernels, decided before numba is imported (compiling.py).
from . import compiling as _compiling  # noqa: E402,F401
