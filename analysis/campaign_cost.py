"""What a design costs on the grid: core-hours and cluster wall time, from measured rates.

The source's campaign, ``designs/full.toml``, is 3,645,000 runs of 10,000 steps; running a
sample of it for its whole length would itself take days. So this script times short runs
of configurations drawn from the design, stratified by arena side Λ and swarm density c
(the two factors that set the swarm size round(c·Λ), hence most of the cost), the other
factors (p, r, ε, τ(0), algorithm) drawn at random within each stratum. Each sampled
configuration is run twice from the same seed, for ``--short`` and ``--long`` steps, in
this process; the difference is the cost of a step after the swarm has left the nest, the
rest the set-up (world, swarm, first steps). A run of the design's length is then predicted
as set-up + steps x step cost, and the design's core-seconds as the sum over strata of
(configurations in the stratum x runs x the stratum's mean predicted run).

Times are CPU seconds of this process (``time.process_time``), which is what a core-hour
counts and what another process on the same machine disturbs least; wall seconds are
recorded beside them. ``--check`` runs the costliest sampled configuration for the design's
whole length once, to test the extrapolation. The parent's bookkeeping (planning the runs,
writing each result) is timed too, to see whether one sweep process keeps up with the
cluster.

Under adaptive replication (a ``[replicate]`` table in the design, or in the file given to
``--replicate``), the number of runs is what the rule's counts come to, so
``--replicate-cells`` design cells (a configuration's algorithms together) are drawn from
each stratum and run under the rule in this process, for ``--replicate-steps`` steps (the
design's by default); a stratum's configurations are then counted at the mean count of its
sampled cells, at the same cost per run as the fixed design's. Both figures are printed:
with the design's runs (``max_runs`` for an adaptive design) per configuration, and under
the rule.

    python -m epuck_swarm.analysis.campaign_cost designs/full.toml --check --out
    out/campaign_cost.json
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from epuck_swarm.design import Configuration, Design, load_design
from epuck_swarm.errors import ConfigError, read_toml
from epuck_swarm.replicate import Replicate, cells, decide, parse_replicate
from epuck_swarm.results import to_row
from epuck_swarm.store import ResultStore
from epuck_swarm.sweep import identity, schedule
from epuck_swarm.trial import run_one

#: The factors whose levels stratify the sample (the swarm is round(c x Λ) robots).
STRATA = ("size", "swarm_density")


def robots(cfg: Configuration) -> int:
    """The swarm size of a configuration, as the grid builds it."""
    v = cfg.as_dict()
    return max(1, round(float(v["swarm_density"]) * int(v["size"])))


def cpu_and_wall(cfg: Configuration, seed: int, steps: int) -> tuple[float, float, Any]:
    """CPU and wall seconds of one run of ``cfg`` cut to ``steps`` steps, and its result."""
    spec = dataclasses.replace(cfg.spec(), steps=steps)
    c0, w0 = time.process_time(), time.perf_counter()
    result = run_one(spec, seed)
    return time.process_time() - c0, time.perf_counter() - w0, result


Strata = dict[tuple, list[Configuration]]


def draw(design: Design, per_stratum: int, seed: int) -> tuple[Strata, Strata]:
    """``per_stratum`` configurations drawn at random from each stratum, and all of them."""
    strata: Strata = defaultdict(list)
    for cfg in design.configurations():
        v = cfg.as_dict()
        strata[tuple(v[k] for k in STRATA)].append(cfg)
    rng = np.random.default_rng(seed)
    sample = {
        key: [
            cfgs[i] for i in rng.choice(len(cfgs), size=min(per_stratum, len(cfgs)), replace=False)
        ]
        for key, cfgs in strata.items()
    }
    return sample, dict(strata)


def measure(design: Design, args: argparse.Namespace) -> dict[str, Any]:
    """Time the sample and the bookkeeping; the design's cost from them."""
    sample, strata = draw(design, args.per_stratum, args.sample_seed)
    warm: dict[
        str, Configuration
    ] = {}  # imports, compiled kernels loaded, each controller's first run: not timed
    for cfgs in sample.values():
        warm.setdefault(cfgs[0].as_dict()["algorithm"], cfgs[0])
    for cfg in warm.values():
        cpu_and_wall(cfg, 0, args.short)
    points = []
    for key, cfgs in sorted(sample.items()):
        for cfg in cfgs:
            run = next(design.runs_of([cfg]))
            # the least CPU time of each length over the repeats (the others carry the
            # machine's noise: a cache refill, a collection), the lengths alternated
            short_cpu = long_cpu = math.inf
            for _ in range(args.repeat):
                short_cpu = min(short_cpu, cpu_and_wall(cfg, run.seed, args.short)[0])
                cpu, long_wall, result = cpu_and_wall(cfg, run.seed, args.long)
                long_cpu = min(long_cpu, cpu)
            if long_cpu <= short_cpu:
                raise ConfigError(
                    "--long",
                    args.long,
                    f"more steps than --short {args.short} by enough to time a step: "
                    f"{cfg.label()} took {long_cpu:.3f} CPU s for {args.long} steps and "
                    f"{short_cpu:.3f} s for {args.short}",
                )
            step = (long_cpu - short_cpu) / (args.long - args.short)
            setup = max(0.0, short_cpu - args.short * step)
            n = robots(cfg)
            points.append(
                {
                    **{k: cfg.as_dict()[k] for k in ("algorithm", "density", *STRATA)},
                    "label": cfg.label(),
                    "robots": n,
                    "step_cpu_s": step,
                    "setup_cpu_s": setup,
                    "long_wall_over_cpu": long_wall / long_cpu,
                    "robot_steps_per_cpu_s": n / step,
                    "run_cpu_s": setup + design.steps * step,
                    "row": to_row(result, **identity(run), status="ok", worker="bench"),
                }
            )
            print(
                f"Λ={key[0]:>3} c={key[1]:<4} {cfg.as_dict()['algorithm']:<10} "
                f"p={cfg.as_dict()['density']:<4} robots={n:>3}: "
                f"{n / step:>9,.0f} robot-steps/s, set-up {setup:.2f} s, "
                f"full run {setup + design.steps * step:6.1f} s",
                flush=True,
            )
    return {"points": points, "strata": strata}


def cost(design: Design, points: list[dict], strata: Strata) -> dict[str, Any]:
    """Core-hours of the design, its largest terms, and the split of a run's cost."""
    by_stratum: dict[tuple, list[dict]] = defaultdict(list)
    for p in points:
        by_stratum[tuple(p[k] for k in STRATA)].append(p)
    core_s = robot_steps = setup_s = 0.0
    terms = []
    for key, cfgs in strata.items():
        mean_run = float(np.mean([p["run_cpu_s"] for p in by_stratum[key]]))
        mean_setup = float(np.mean([p["setup_cpu_s"] for p in by_stratum[key]]))
        runs = len(cfgs) * design.runs
        term = runs * mean_run
        core_s += term
        setup_s += runs * mean_setup
        robot_steps += runs * design.steps * sum(robots(c) for c in cfgs) / len(cfgs)
        terms.append({"size": key[0], "swarm_density": key[1], "core_hours": term / 3600})
    terms.sort(key=lambda t: -t["core_hours"])
    total_h = core_s / 3600
    # A step's cost as fixed + per robot: least squares over the sample.
    n = np.array([p["robots"] for p in points], dtype=float)
    step = np.array([p["step_cpu_s"] for p in points])
    per_robot, fixed = np.polyfit(n, step, 1)
    robot_share = robot_steps * per_robot / core_s
    by_size: dict[Any, float] = defaultdict(float)
    for t in terms:
        by_size[t["size"]] += t["core_hours"]
    return {
        "runs": sum(len(c) for c in strata.values()) * design.runs,
        "robot_steps": robot_steps,
        "core_hours": total_h,
        "robot_steps_per_cpu_s": robot_steps / core_s,
        "setup_share": setup_s / core_s,
        "per_robot_step_us": per_robot * 1e6,
        "fixed_per_step_us": fixed * 1e6,
        "robot_proportional_share": robot_share,
        "share_by_size": {str(k): v / total_h for k, v in sorted(by_size.items())},
        "largest_terms": terms[:5],
    }


def adaptive(
    design: Design, rule: Replicate, points: list[dict], args: argparse.Namespace
) -> dict[str, Any]:
    """Runs and core-hours of ``design`` under ``rule``, from cells run under it per stratum."""
    strata: dict[tuple, list[list[Configuration]]] = defaultdict(list)
    for cell in cells(design.configurations()):
        v = cell[0].as_dict()
        strata[tuple(v[k] for k in STRATA)].append(cell)
    rng = np.random.default_rng(args.sample_seed + 1)
    steps = args.replicate_steps or design.steps
    per_run = defaultdict(list)
    for p in points:
        per_run[tuple(p[k] for k in STRATA)].append(p["run_cpu_s"])
    core_s = runs = 0.0
    counted = []
    for key, group in sorted(strata.items()):
        picks = rng.choice(len(group), size=min(args.replicate_cells, len(group)), replace=False)
        counts = []
        for cell in (group[i] for i in picks):
            values: list[dict[int, float]] = [{} for _ in cell]
            while not (count := decide(values, rule)).decided:
                for j, cfg in enumerate(cell):
                    for i in range(len(values[j]), count.runs):
                        run = design.run_of(cfg, i)
                        spec = dataclasses.replace(cfg.spec(), steps=steps)
                        values[j][i] = float(getattr(run_one(spec, run.seed), rule.measure))
            counts.append(count.runs)
            counted.append({"size": key[0], "swarm_density": key[1], "runs": count.runs,
                            "cell": " ".join(f"{k}={v}" for k, v in cell[0].values
                                             if k != "algorithm")})  # fmt: skip
            print(f"Λ={key[0]:>3} c={key[1]:<4} cell of {len(cell)}: {count.runs} runs each",
                  flush=True)  # fmt: skip
        configs = sum(len(c) for c in group)
        runs += configs * float(np.mean(counts))
        core_s += configs * float(np.mean(counts)) * float(np.mean(per_run[key]))
    return {
        "rule": rule.describe(),
        "count_steps": steps,
        "runs": runs,
        "core_hours": core_s / 3600,
        "cells": counted,
    }


def rule_of(design: Design, path: Path | None) -> Replicate | None:
    """The ``[replicate]`` table of ``path`` (a design or any TOML file), else the design's."""
    if path is None:
        return design.replicate
    data = read_toml(path, "--replicate", "FILE")
    if "replicate" not in data:
        raise ConfigError("--replicate", str(path), "a TOML file with a [replicate] table")
    return parse_replicate(data["replicate"], path.name)


def bookkeeping(design: Design, row: dict[str, Any], writes: int) -> dict[str, float]:
    """The sweep process's own time: planning the runs, and storing one run's row."""
    t0 = time.perf_counter()
    schedule(design, set())
    plan_s = time.perf_counter() - t0
    configs = design.configurations()[:200]
    t0 = time.perf_counter()
    n = sum(1 for _ in design.runs_of(configs))
    ids_per_s = n / (time.perf_counter() - t0)
    runs = list(design.runs_of(configs))[:writes]
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        with ResultStore(Path(tmp)) as store:  # journal and batches, as a sweep stores rows
            for run in runs:
                store.add({**row, **identity(run)})
        store_s = (time.perf_counter() - t0) / len(runs)
    return {"plan_s": plan_s, "run_ids_per_s": ids_per_s, "store_s": store_s}


def _hours(h: float) -> str:
    return f"{h:,.0f}" if h >= 100 else f"{h:.3g}"


def main(argv: list[str] | None = None) -> int:
    """Measure, print the summary, write the JSON."""
    p = argparse.ArgumentParser(
        prog="python -m epuck_swarm.analysis.campaign_cost", description=__doc__
    )
    p.add_argument("design", type=Path, help="a grid design (designs/full.toml)")
    p.add_argument("--out", type=Path, required=True, help="the JSON written")
    p.add_argument("--per-stratum", type=int, default=1, help="configurations per (Λ, c)")
    p.add_argument("--short", type=int, default=200, help="steps of the short run")
    p.add_argument("--long", type=int, default=2000, help="steps of the long run")
    p.add_argument(
        "--repeat", type=int, default=1, help="times each length is run (the least CPU counts)"
    )
    p.add_argument("--cores", type=int, default=100, help="the cluster's cores")
    p.add_argument("--sample-seed", type=int, default=1, help="seed of the draw")
    p.add_argument("--check", action="store_true", help="run the costliest once in full")
    p.add_argument(
        "--replicate", type=Path, default=None, help="a TOML file whose [replicate] applies"
    )
    p.add_argument("--replicate-cells", type=int, default=1, help="cells per (Λ, c) run")
    p.add_argument(
        "--replicate-steps", type=int, default=0, help="steps of those runs (the design's)"
    )
    args = p.parse_args(argv)
    if not 0 < args.short < args.long:
        p.error(f"--short {args.short} and --long {args.long}: need 0 < short < long")
    if args.per_stratum < 1 or args.cores < 1 or args.replicate_cells < 1 or args.repeat < 1:
        p.error("--per-stratum, --cores, --replicate-cells and --repeat: integers >= 1")
    if args.replicate_steps < 0:
        p.error("--replicate-steps: an integer >= 0 (0: the design's steps)")
    try:
        design = load_design(args.design)
        design.check()
        rule = rule_of(design, args.replicate)
        measured = measure(design, args)
    except ConfigError as e:
        print(f"campaign_cost: error: {e}", file=sys.stderr)
        return 2
    points = measured["points"]
    summary = cost(design, points, measured["strata"])
    book = bookkeeping(design, points[0]["row"], writes=50)
    heaviest = max(points, key=lambda q: q["run_cpu_s"])
    mean_run = summary["core_hours"] * 3600 / summary["runs"]
    summary |= {
        "cores": args.cores,
        "wall_hours": summary["core_hours"] / args.cores + heaviest["run_cpu_s"] / 3600,
        "runs_per_s_at_cores": args.cores / mean_run,
        "longest_run_cpu_s": heaviest["run_cpu_s"],
        "bookkeeping": book,
    }
    if args.check:
        cfg = next(c for c in measured["strata"][tuple(heaviest[k] for k in STRATA)]
                   if c.label() == heaviest["label"])  # fmt: skip
        full_cpu, _, _ = cpu_and_wall(cfg, next(design.runs_of([cfg])).seed, design.steps)
        summary["check"] = {
            "label": heaviest["label"],
            "predicted_cpu_s": heaviest["run_cpu_s"],
            "measured_cpu_s": full_cpu,
        }
    if rule is not None:  # the fixed figures above are the design's runs (max_runs) each
        summary["replicate"] = adaptive(design, rule, points, args)
        summary["replicate"]["share_of_core_hours"] = (
            summary["replicate"]["core_hours"] / summary["core_hours"]
        )
    for q in points:
        q.pop("row")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"summary": summary, "points": points}, indent=1))
    print(json.dumps(summary, indent=1))
    if rule is not None:
        a = summary["replicate"]
        print(
            f"core-hours: {_hours(summary['core_hours'])} with {design.runs} runs per "
            f"configuration; {_hours(a['core_hours'])} under [replicate] ({rule.describe()}; "
            f"counts from runs of {a['count_steps']} steps): "
            f"{100 * a['share_of_core_hours']:.1f} %, {a['runs']:,.0f} runs"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
