"""Scenario files (TOML): a world and a trial in one file, run with ``epuck-swarm run FILE``.

Top-level keys are the ``run`` flags in snake case (``algorithm``, ``backend``,
``distribution``, ``size``, ``density``, ``ratio``, ``tau``, ``swarm_density``, ``steps``,
``record_every``, ``seed``, ``runs``, ``world``, ``controller``) plus ``description``;
``[params.<section>]`` tables override engine or controller parameters. ``controller`` names a
controller that is neither built in nor installed (a Python file or ``module:attr``, as
``--controller``). A ``world`` or ``controller`` file's path is relative to the file.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from epuck_swarm.errors import ConfigError, read_toml

SPEC_KEYS = (
    "algorithm",
    "backend",
    "distribution",
    "size",
    "density",
    "ratio",
    "tau",
    "swarm_density",
    "steps",
    "record_every",
    "world",
    "controller",
)
RUN_KEYS = ("seed", "runs")
OTHER_KEYS = ("description", "params")

#: Where the packaged scenario files live (the README demo is ``demo.toml``).
SCENARIO_DIR = Path(__file__).resolve().parent


@dataclass(frozen=True)
class Scenario:
    """A parsed scenario file.

    Attributes:
        spec: RunSpec keyword arguments (including ``params``).
        seed: the first seed, if the file sets one.
        runs: how many runs, if the file sets it.
        description: free text for people.
        name: the file's name, as errors and warnings name it.
    """

    spec: dict[str, Any]
    seed: int | None
    runs: int | None
    description: str
    name: str = ""


def load_scenario(path: str | Path) -> Scenario:
    """Parse and check a scenario file; one-line ConfigErrors for every problem."""
    path = Path(path)
    data = read_toml(path, "scenario file", "scenario file")
    allowed = SPEC_KEYS + RUN_KEYS + OTHER_KEYS
    for key in data:
        if key not in allowed:
            raise ConfigError(f"{path.name}: {key}", data[key], "a key among " + ", ".join(allowed))
    spec = {k: data[k] for k in SPEC_KEYS if k in data}
    if "world" in spec:
        from epuck_swarm.plan import world_keywords

        w = Path(str(spec["world"]))
        spec["world"] = str(w if w.is_absolute() else (path.parent / w))
        # a key against the world file's own factors is an error naming both
        spec = world_keywords(spec, lambda key: f"{path.name}: {key}")
    controller = spec.get("controller")
    if isinstance(controller, str) and controller.endswith(".py"):
        c = Path(controller)
        spec["controller"] = str(c if c.is_absolute() else (path.parent / c))
    params = data.get("params", {})
    if not isinstance(params, dict) or not all(isinstance(v, dict) for v in params.values()):
        raise ConfigError(f"{path.name}: params", params, "tables [params.<section>]")
    from epuck_swarm.runspec import check_table

    if isinstance(spec.get("controller"), str):  # loaded first: its table is known then
        from epuck_swarm import registry

        registry.resolve(
            spec["controller"], spec.get("controller_sha256"), f"{path.name}: controller"
        )
    for section, values in params.items():  # errors name the TOML table, not --param
        check_table(section, values, path.name)
    spec["params"] = {k: dict(v) for k, v in params.items()}
    seed = data.get("seed")
    runs = data.get("runs")
    return Scenario(
        spec=spec,
        seed=seed,
        runs=runs,
        description=str(data.get("description", "")),
        name=path.name,
    )
