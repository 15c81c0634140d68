"""``epuck-swarm compare``: one world, algorithm and seeds on both backends, side by side.

(Given a design file instead, the whole design runs on both backends: :mod:`.crossval`.)

Both backends count time in source steps (the controllers' unit), so the two time series share
their sample times; the table and the plot put E_P(t), E_NP(t) and tau(t) of the grid and the
continuous run next to each other, and the output states what one step means on each.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING

from ..backends import BACKENDS
from ..errors import ConfigError
from .common import (
    add_spec_flags,
    check_output_file,
    print_json,
    progress_bar,
    seeds_for,
    spec_from_args,
)
from .crossval import cmd_compare_design, is_design
from .run import _mapping, _mean, _source, mean_series, motion_means, watching_compiles

if TYPE_CHECKING:  # the engine is imported when the runs start
    from ..trial import TrialResult

#: The measures compared, in table order.
MEASURES = ("E_P", "E_NP", "tau")


def add_parser(sub) -> None:
    """Register the ``compare`` subcommand."""
    p = sub.add_parser(
        "compare",
        help="run one configuration, or a whole design, on the grid and the continuous backend",
        description="Run the same world, algorithm and seeds on both backends and show "
        "E_P(t), E_NP(t) and tau(t) side by side (a table and a PNG plot). SOURCE is a "
        "scenario (.toml) or a world file; its 'backend' key is ignored. "
        "Given a design file (.toml with [factors]) and --out DIR, every configuration runs "
        "on both backends with the same seeds, resumably, and the backends' agreement is "
        "printed (docs/cross-validation.md).",
    )
    p.add_argument(
        "source",
        metavar="WORLD_SCENARIO_OR_DESIGN",
        nargs="?",
        help="a scenario (.toml), world file (epuck-swarm world generate) or "
        "design (.toml with [factors]); default: generate the world from the "
        "flags, as run does",
    )
    add_spec_flags(p, backend=False)  # both backends run: no --backend
    g = p.add_argument_group("runs and output")
    g.add_argument(
        "--seed",
        type=int,
        help="seed of the first run; run i uses seed + i (default: the scenario's, else 0)",
    )
    g.add_argument("--runs", type=int, help="runs per backend (default: the scenario's, else 1)")
    g.add_argument(
        "--plot",
        type=Path,
        metavar="FILE.png",
        help="where the plot goes (default: compare_<source name>.png, or "
        "compare_flags.png without a source)",
    )
    g.add_argument(
        "--stuck-map",
        type=Path,
        metavar="FILE.png",
        help="where the heat map of the continuous robots' stuck steps goes "
        "(default: beside the plot, <plot name>_stuck.png)",
    )
    g.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    g.add_argument("--quiet", action="store_true", help="no progress bar, no table")
    d = p.add_argument_group("a design on both backends (SOURCE is a design file)")
    d.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        help="the sweep directory of the paired runs (required with a design)",
    )
    d.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="local worker processes (default: the usable CPUs; 1 runs in this "
        "process); with --scheduler local, the LocalCluster's workers",
    )
    d.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="send the runs to a Dask cluster, e.g. tcp://host:8786; 'local' "
        "starts a Dask LocalCluster here",
    )
    p.set_defaults(func=cmd_compare)


def cmd_compare(args) -> int:
    """Run both backends on the same seeds, print the table, write the plot."""
    if is_design(args.source):
        return cmd_compare_design(args)
    from ..plan import resolve
    from ..trial import run_one

    for flag in ("out", "workers", "scheduler"):
        if getattr(args, flag) is not None:
            raise ConfigError(
                f"--{flag}",
                getattr(args, flag),
                "nothing without a DESIGN (a scenario or world compares one configuration)",
            )
    args.demo = False  # _source (shared with run) reads it
    base, file_seed, file_runs, description, where = _source(args)
    base.pop("backend", None)
    args.backend = None
    seed = args.seed if args.seed is not None else (file_seed if file_seed is not None else 0)
    n_runs = args.runs if args.runs is not None else (file_runs if file_runs is not None else 1)
    seeds = seeds_for(seed, n_runs)
    chatty = not (args.quiet or args.json)
    if chatty and description:
        print(description, file=sys.stderr)
    name = Path(args.source).stem if args.source else "flags"
    plot = check_output_file(args.plot or Path(f"compare_{name}.png"), "--plot")
    stuck_map = check_output_file(
        args.stuck_map or plot.with_name(f"{plot.stem}_stuck.png"), "--stuck-map"
    )
    out: dict[str, dict] = {}
    runs: dict[str, list[TrialResult]] = {}
    for backend in ("grid", "continuous"):
        spec = spec_from_args(args, base | {"backend": backend}, where, warn=backend == "grid")
        plans = [resolve(spec, s) for s in seeds]  # every error before the first step
        for note in plans[0].notes if backend == "grid" and not args.quiet else ():
            print(f"note: {note}", file=sys.stderr)
        bar = progress_bar(spec.steps * len(seeds), f"{spec.algorithm}/{backend}", chatty)
        try:
            with watching_compiles(bar, args.quiet):
                runs[backend] = [run_one(p, progress=bar.update if bar else None) for p in plans]
        finally:
            if bar:
                bar.close()
        out[backend] = _summary(runs[backend])
    write_plot(out, plot, title=_title(out))
    write_stuck_map(
        runs["continuous"],
        plans[0].world,
        stuck_map,
        title=f"where continuous robots were stuck\n{_title(out)}, "
        f"{len(seeds)} run(s) of {spec.steps} steps",
    )
    summary = {
        "algorithm": out["grid"]["config"]["algorithm"],
        "seeds": seeds,
        "time_mapping": {b: out[b]["time_mapping"] for b in out},
        "backends": out,
        "table": table_rows(out),
        "plot": str(plot),
        "stuck_map": str(stuck_map),
    }
    if args.json:
        print_json(summary)
    elif not args.quiet:
        print_table(summary)
    return 0


def _summary(results: list[TrialResult]) -> dict:
    return {
        "E_P": _mean([r.E_P for r in results]),
        "E_NP": _mean([r.E_NP for r in results]),
        **motion_means(results),
        "runs": [r.final() for r in results],
        "series": mean_series(results),
        "step_seconds": results[0].step_seconds,
        "time_mapping": _mapping(results[0]),
        "config": results[0].config,
        "wall_seconds": sum(r.wall_seconds for r in results),
    }


def table_rows(out: dict[str, dict]) -> list[dict]:
    """One row per sample time: every measure on every backend (None where missing)."""
    grid, cont = out["grid"]["series"], out["continuous"]["series"]
    times = sorted(set(grid["t"]) | set(cont["t"]))
    rows = []
    for t in times:
        row: dict = {"t": t}
        for backend, s in (("grid", grid), ("continuous", cont)):
            i = s["t"].index(t) if t in s["t"] else None
            for m in MEASURES:
                row[f"{m}:{backend}"] = None if i is None else s[m][i]
        rows.append(row)
    return rows


def _fmt(v) -> str:
    return "    -" if v is None else f"{v:5.3f}"


def print_table(summary: dict) -> None:
    """The side-by-side table on stdout."""
    cfg = summary["backends"]["grid"]["config"]
    print(_title(summary["backends"]))
    for text in summary["time_mapping"].values():
        print(f"time mapping: {text}")
    heads = [f"{m} {b[:4]}" for m in MEASURES for b in BACKENDS[::-1]]
    print(f"{'t':>6}  " + "  ".join(f"{h:>9}" for h in heads))
    for row in summary["table"]:
        cells = [_fmt(row[f"{m}:{b}"]) for m in MEASURES for b in BACKENDS[::-1]]
        print(f"{row['t']:>6}  " + "  ".join(f"{c:>9}" for c in cells))
    for b in BACKENDS[::-1]:
        s = summary["backends"][b]
        print(
            f"final {b}: E_P = {_fmt(s['E_P'])}, E_NP = {_fmt(s['E_NP'])}, stuck "
            f"{_fmt(s['stuck_share'])} of the moving robot-steps (wall "
            f"{s['wall_seconds']:.1f} s)"
        )
    print(f"plot: {summary['plot']}  ({cfg['steps']} steps, seeds {summary['seeds']})")
    print(f"where continuous robots were stuck: {summary['stuck_map']}")


def _title(out: dict[str, dict]) -> str:
    cfg = out["grid"]["config"]  # the plan's record: a world file's own factors
    return (
        f"{cfg['algorithm']}: Lambda={cfg['size']} {cfg['distribution']} "
        f"p={cfg['density']} r={cfg['ratio']} tau0={cfg['tau']} c={cfg['swarm_density']}"
    )


def write_stuck_map(results: list[TrialResult], world, path: Path, title: str) -> Path:
    """The heat map of stuck robot-steps per cell, summed over ``results``."""
    from epuck_swarm.analysis.plots import plot_stuck_map

    cells = [c for r in results for c in r.motion["stuck_cells"]]
    counts = [k for r in results for k in r.motion["stuck_counts"]]
    return plot_stuck_map(cells, counts, world.size, path, title, items=world.items)


def write_plot(out: dict[str, dict], path: Path, title: str = "") -> Path:
    """E_P(t), E_NP(t) and tau(t), grid solid and continuous dashed, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(MEASURES), figsize=(12, 3.6), sharex=True)
    for ax, m in zip(axes, MEASURES, strict=True):
        for backend, style in (("grid", "-"), ("continuous", "--")):
            s = out[backend]["series"]
            ax.plot(s["t"], [float("nan") if v is None else v for v in s[m]], style, label=backend)
        ax.set_title(m.replace("tau", "τ") + "(t)")
        ax.set_xlabel("t (source steps)")
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
    axes[0].legend()
    # One line per backend: the continuous mapping alone is about as wide as the figure.
    foot = "\n".join(out[b]["time_mapping"] for b in ("grid", "continuous"))
    fig.suptitle(title)
    fig.text(0.5, 0.005, foot, ha="center", va="bottom", fontsize=7)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
