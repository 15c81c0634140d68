"""Pieces shared by the subcommands: run flags, progress bars, JSON output."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path
from typing import Any

from .. import catalogue
from ..errors import ConfigError
from ..plan import world_keywords
from ..runspec import RunSpec, params_from_text, unused_sections
from ..seeding import check_seed


def add_spec_flags(p: argparse.ArgumentParser, backend: bool = True) -> None:
    """The flags that make a RunSpec (each defaults to None so files can fill it in).

    Args:
        p: the subcommand's parser.
        backend: add ``--backend`` (``compare`` runs both backends and has none).
    """
    d = RunSpec.__dataclass_fields__
    g = p.add_argument_group("trial configuration (flags override a scenario file)")
    g.add_argument(
        "--algorithm",
        help=f"controller: a built-in ({', '.join(catalogue.CONTROLLERS)}) or an installed "
        f"plugin's name; 'epuck-swarm controllers' lists them (default "
        f"{d['algorithm'].default})",
    )
    g.add_argument(
        "--controller",
        metavar="FILE.py|MODULE:ATTR",
        help="run the controller a Python file or an importable module defines (its "
        "SPEC = ControllerSpec(...); docs/controllers.md), instead of --algorithm",
    )
    if backend:
        g.add_argument("--backend", help=f"continuous or grid (default {d['backend'].default})")
    g.add_argument(
        "--distribution",
        help=f"item distribution epsilon: {', '.join(catalogue.GENERATORS)} "
        f"(default {d['distribution'].default})",
    )
    g.add_argument(
        "--size",
        type=int,
        metavar="LAMBDA",
        help=f"arena side in cells, one cell = one e-puck diameter, 7 cm "
        f"(default {d['size'].default})",
    )
    g.add_argument(
        "--density",
        type=float,
        metavar="P",
        help=f"fraction of cells holding an item, (0, 1] (default {d['density'].default})",
    )
    g.add_argument(
        "--ratio",
        type=float,
        metavar="R",
        help=f"fraction of items that are prioritized, [0, 1] (default {d['ratio'].default})",
    )
    g.add_argument(
        "--tau",
        type=float,
        metavar="TAU0",
        help=f"tau(0), fraction of robots starting on P items, [0, 1] (default {d['tau'].default})",
    )
    g.add_argument(
        "--swarm-density",
        type=float,
        metavar="C",
        help=f"robots = round(C x LAMBDA), (0, 1] (default {d['swarm_density'].default})",
    )
    g.add_argument(
        "--steps",
        type=int,
        help=f"trial length in source steps; on the continuous backend one step = the time "
        f"to cover a grid move's mean length (1.207 cells) at cruise speed, 0.845 s "
        f"(default {d['steps'].default})",
    )
    g.add_argument(
        "--record-every",
        type=int,
        metavar="STEPS",
        help=f"time-series period in steps (default {d['record_every'].default})",
    )
    g.add_argument(
        "--webots",
        type=Path,
        metavar="SCRIPT.py",
        help="run a Webots e-puck controller script on every robot (continuous backend; "
        "docs/webots.md): --algorithm webots --param webots.script=SCRIPT.py",
    )
    g.add_argument(
        "--webots-strict",
        action="store_true",
        help="a fault in a Webots script ends the run (default: only its robot stops)",
    )
    g.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="SECTION.NAME=VALUE",
        help="override a parameter of a section: body, sensors, navigation, physics, grid "
        "(the grid backend's own choices), faults or a controller, e.g. navigation.depth=4, "
        "grid.skip_blocked=false or honey_bee.t_wait=300 (repeatable)",
    )


#: The run flags that set a RunSpec field of the same name.
FLAG_KEYS = (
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
)


def spec_from_args(
    args: argparse.Namespace,
    base: dict[str, Any] | None = None,
    where: str = "",
    warn: bool = True,
) -> RunSpec:
    """A RunSpec from defaults < ``base`` (a scenario file) < flags (``--param`` text parsed).

    Args:
        args: the parsed flags.
        base: the scenario file's keys.
        where: the scenario file's name, as warnings name its tables.
        warn: say on stderr which parameter tables the run does not use (another
            algorithm's): a run ignores them, and whoever wrote them meant something else.
    """
    kw: dict[str, Any] = dict(base or {})
    params = {k: dict(v) for k, v in kw.pop("params", {}).items()}
    from_file = set(params)
    for key in FLAG_KEYS:
        value = getattr(args, key, None)
        if value is not None:
            kw[key] = value
    controller = getattr(args, "controller", None)
    if controller is not None:
        if getattr(args, "algorithm", None) is not None:
            raise ConfigError(
                "--algorithm",
                args.algorithm,
                "nothing with --controller (the controller it loads names itself)",
            )
        kw.pop("algorithm", None)  # the flag overrides a scenario file's controller
        kw["controller"] = controller
    if kw.get("controller") is not None:  # loaded first: its --param section is known then
        from .. import registry

        kw.setdefault("algorithm", registry.resolve(kw["controller"]).name)
    flags = params_from_text(getattr(args, "param", []) or [])
    for section, values in flags.items():
        params.setdefault(section, {}).update(values)
    _webots_flags(args, kw, params)
    if getattr(args, "world_file", None):
        kw["world"] = str(args.world_file)
    kw = world_keywords(kw)  # a world file's factors; a flag against one is an error
    if getattr(args, "backend", None) is None and kw.get("backend") == "grid":
        why = _continuous_only(kw.get("algorithm", "naive"), params)
        if why:  # a scenario file's grid, against a flag only the continuous body has
            kw["backend"] = "continuous"
            if not getattr(args, "quiet", False):
                print(f"note: {why}: running on the continuous backend", file=sys.stderr)
    spec = RunSpec(**kw, params=params)
    for section in unused_sections([spec.algorithm], params) if warn else ():
        given = []
        if section in from_file:
            given.append(f"{where}: [params.{section}]" if where else f"[params.{section}]")
        if section in flags:
            given.append(", ".join(f"--param {section}.{k}" for k in flags[section]))
        print(
            f"warning: {' and '.join(given)} not used: the algorithm is {spec.algorithm}, "
            f"not {section}",
            file=sys.stderr,
        )
    return spec


def _webots_flags(args: argparse.Namespace, kw: dict[str, Any], params: dict) -> None:
    """``--webots SCRIPT.py`` and ``--webots-strict`` as the webots controller's settings."""
    script = getattr(args, "webots", None)
    strict = getattr(args, "webots_strict", False)
    if script is None and not strict:
        return
    if script is not None:
        given = getattr(args, "algorithm", None)
        if given not in (None, "webots"):
            raise ConfigError("--algorithm", given, "webots, or nothing, with --webots")
        kw["algorithm"] = "webots"
        params.setdefault("webots", {})["script"] = str(script)
    if strict:
        if kw.get("algorithm") != "webots":
            raise ConfigError("--webots-strict", True, "given with --webots SCRIPT.py")
        params.setdefault("webots", {})["strict"] = True


def _continuous_only(algorithm: str, params: dict[str, dict[str, Any]]) -> str:
    """Why a run with these settings needs the continuous backend, or ''."""
    from .. import registry
    from ..config import engine_with
    from ..runspec import beyond_grid

    try:
        beyond = beyond_grid(engine_with(params).sensors)
        spec = registry.get(algorithm)
    except ConfigError:
        return ""  # RunSpec reports it
    if beyond is not None:
        return f"sensors.{beyond[0]} = {beyond[1]}"
    return "" if spec.runs_on("grid") else f"{algorithm} drives its wheels itself"


def seeds_for(seed: int, runs: int) -> list[int]:
    """The seeds of ``runs`` runs starting at ``seed``: seed, seed + 1, ..."""
    check_seed(seed)
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        raise ConfigError("--runs", runs, "an integer >= 1")
    check_seed(seed + runs - 1, "--seed + --runs")
    return [seed + i for i in range(runs)]


def progress_bar(total: int, desc: str, enabled: bool):
    """A tqdm bar with rate and ETA on stderr, or a no-op when disabled."""
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(
        total=total,
        desc=desc,
        unit="step",
        unit_scale=True,
        file=sys.stderr,
        dynamic_ncols=True,
        mininterval=0.5,
    )


def clean_json(value: Any) -> Any:
    """NaN and infinities as null, tuples as lists, paths as strings (strict JSON)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): clean_json(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [clean_json(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    if hasattr(value, "item"):  # numpy scalars
        return clean_json(value.item())
    return value


def check_output_file(path: Path, field: str = "--out") -> Path:
    """Refuse, before any run, an output file that could not be written at the end.

    ``path`` must not be a directory, and a file must be creatable in its folder (or the
    nearest existing folder above it: the missing ones are created when the file is
    written). Anything else would cost the whole trial and then fail.

    Raises:
        ConfigError: naming ``field``.
    """
    from ..files import unwritable

    allowed = "a file path in a writable directory"
    if path.is_dir():
        raise ConfigError(field, str(path), f"{allowed} (this is a directory)")
    if path.exists() and not os.access(path, os.W_OK):
        raise ConfigError(field, str(path), f"{allowed} (this file is read-only)")
    why = unwritable(path.parent)
    if why:
        raise ConfigError(field, str(path), f"{allowed} ({why})")
    return path


def check_output_dir(path: Path, field: str = "--out") -> Path:
    """Refuse, before any run, an output directory nothing could be written in.

    Raises:
        ConfigError: naming ``field``, for a file or a place where no file can be created.
    """
    from ..files import unwritable

    if path.exists() and not path.is_dir():
        raise ConfigError(field, str(path), "a directory (this is a file)")
    why = unwritable(path)
    if why:
        raise ConfigError(field, str(path), f"a writable directory ({why})")
    return path


def print_json(obj: Any) -> None:
    """Exactly one strict JSON object on stdout."""
    sys.stdout.write(json.dumps(clean_json(obj), allow_nan=False) + "\n")


def add_executor_flags(p: argparse.ArgumentParser, workers_note: str = "") -> None:
    """``--workers``, ``--scheduler``, ``--quiet`` and ``--json`` of the executor commands.

    ``sweep`` and ``tune`` run on the same executors; :func:`check_executor_args` checks them.
    """
    p.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="local worker processes (default: the usable CPUs; 1 runs in this "
        f"process{workers_note}); with --scheduler local, the LocalCluster's workers",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="send the runs to a Dask cluster, e.g. tcp://host:8786; 'local' starts "
        "a Dask LocalCluster here",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def check_executor_args(args: argparse.Namespace) -> None:
    """One-line errors for the flags of :func:`add_executor_flags` and an ``--out`` directory."""
    from ..errors import ConfigError
    from ..sweep import LOCAL_DASK

    if args.workers is not None and args.workers < 1:
        raise ConfigError("--workers", args.workers, "an integer >= 1")
    if args.scheduler and args.scheduler != LOCAL_DASK and args.workers is not None:
        raise ConfigError(
            "--workers",
            args.workers,
            "nothing with a remote --scheduler (the cluster's workers decide)",
        )
    check_output_dir(args.out)
