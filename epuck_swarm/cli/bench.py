"""``epuck-swarm bench``: simulation rates at stated sizes, with the split per part."""

from __future__ import annotations

import sys

from ..bench import STANDARD, Point, machine, run_point
from ..errors import ConfigError
from .common import print_json


def add_parser(sub) -> None:
    """Register the ``bench`` subcommand."""
    p = sub.add_parser(
        "bench",
        help="measure robot-ticks per second",
        description="Robot-ticks per second (continuous; a tick is one control tick of "
        "physics substeps) or robot-steps per second (grid), world building not timed. With no "
        "size flags: the standard table (50 and 500 robots, p = 0.2 and 0.9, Lambda = 500).",
    )
    p.add_argument(
        "--backend", default="continuous", help="continuous or grid (default continuous)"
    )
    p.add_argument("--algorithm", default="naive", help="controller (default naive)")
    p.add_argument("--size", type=int, metavar="LAMBDA", help="arena side in cells")
    p.add_argument("--density", type=float, metavar="P", help="item density")
    p.add_argument("--robots", type=int, metavar="N", help="swarm size")
    p.add_argument(
        "--ticks",
        type=int,
        default=140,
        metavar="K",
        help="ticks to time per point (default 140 = 20 steps continuous)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON list, one object per point")
    p.add_argument("--time-mapping", action="store_true",
                   help="instead: cells covered per source step on both backends, in the open, "
                   "in a corridor and in the crowd at the nest (epuck_swarm.timemap)")
    p.set_defaults(func=cmd_bench)


def cmd_bench(args) -> int:
    """Run the benchmark points and print them."""
    if args.time_mapping:
        return _time_mapping(args)
    if args.ticks is None or args.ticks < 1:
        raise ConfigError("--ticks", args.ticks, "an integer >= 1")
    if args.size is None and args.density is None and args.robots is None:
        grid = STANDARD
    else:
        size = args.size if args.size is not None else 500
        density = args.density if args.density is not None else 0.2
        robots = args.robots if args.robots is not None else size
        grid = [(size, density, robots)]
    for size, _, robots in grid:
        if robots < 1 or robots > size:
            raise ConfigError(
                "--robots", robots, f"an integer in [1, {size}] (c = N / LAMBDA <= 1)"
            )
    rows = []
    if not args.json:
        print(f"machine: {machine()}", file=sys.stderr)
    for size, density, robots in grid:
        row = run_point(Point(args.backend, args.algorithm, size, density, robots, args.ticks))
        rows.append(row)
        if not args.json:
            unit = "tick" if row["backend"] == "continuous" else "step"
            parts = ", ".join(f"{k[:-6]} {v:.0%}" for k, v in row.items() if k.endswith("_share"))
            print(
                f"{row['backend']:>10} {row['algorithm']:>10} size {size:4d} p {density:4.2f} "
                f"robots {row['robots']:4d}: {row['robot_ticks_per_s']:10,.0f} robot-{unit}s/s "
                f"({row['seconds_per_tick'] * 1e3:.2f} ms/{unit}; {parts})"
            )
    if args.json:
        print_json(rows)
    return 0


def _time_mapping(args) -> int:
    """Print cells per step per backend and situation (``--time-mapping``)."""
    from ..timemap import measure

    rows = measure()
    if args.json:
        print_json(rows)
        return 0
    print(f"machine: {machine()}")
    print("cells covered per source step by robots that asked to move")
    print(f"{'backend':>10}  {'open':>6}  {'corridor':>8}  {'nest':>6}  step")
    for r in rows:
        step = "one cell move" if r["backend"] == "grid" else f"{r['step_seconds']:.3f} s"
        print(f"{r['backend']:>10}  {r['open']:6.2f}  {r['corridor']:8.2f}  {r['nest']:6.2f}  "
              f"{step}")
    return 0
