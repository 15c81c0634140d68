"""``epuck-swarm bench``: simulation rates at stated sizes, timed as a real run runs."""

from __future__ import annotations

from ..backends import BACKENDS
from ..bench import (
    SCALING,
    STANDARD,
    WARMUP_STEPS,
    WINDOW_STEPS,
    Point,
    checkpoint_point,
    machine,
    run_point,
)
from ..errors import ConfigError
from .common import print_json


def add_parser(sub) -> None:
    """Register the ``bench`` subcommand."""
    p = sub.add_parser(
        "bench",
        help="measure robot-ticks per second (continuous) or robot-steps per second (grid)",
        description="Time a window of a real run (Recorder included) after the swarm has "
        "left the nest, split into physics, avoidance, sensing, controllers and observers; "
        "for the continuous backend also substeps_per_tick, substep_seconds (one space.step "
        "of the run's own space) and overhead_ratio = tick / (substeps x substep), and for "
        "information floor_ratio = tick / one raw pymunk step of the same scene. World "
        "building and set-up are timed apart "
        "(setup_seconds). With no size flags: the standard table (50 and 500 robots, "
        "p = 0.2 and 0.9, Lambda = 500).",
    )
    p.add_argument(
        "--backend", default="continuous", help="continuous or grid (default continuous)"
    )
    p.add_argument("--algorithm", default="naive", help="controller (default naive)")
    p.add_argument(
        "--webots",
        metavar="SCRIPT.py",
        help="the robots run this Webots controller script (--algorithm webots; docs/webots.md)",
    )
    p.add_argument("--size", type=int, metavar="LAMBDA", help="arena side in cells")
    p.add_argument("--density", type=float, metavar="P", help="item density")
    p.add_argument(
        "--robots",
        type=int,
        metavar="N",
        help="swarm size (may exceed LAMBDA: "
        "the extra robots start on the free cells nearest the nest)",
    )
    p.add_argument(
        "--ticks",
        type=int,
        metavar="K",
        help="ticks to time (continuous; rounded "
        "up to whole steps) or steps (grid); default "
        f"{WINDOW_STEPS['continuous']} steps continuous, {WINDOW_STEPS['grid']} "
        "grid",
    )
    p.add_argument(
        "--warmup",
        type=int,
        default=WARMUP_STEPS,
        metavar="STEPS",
        help=f"untimed steps first, so the swarm has left the nest (default {WARMUP_STEPS})",
    )
    p.add_argument(
        "--scaling",
        action="store_true",
        help="the scaling table: 50, 200, 500, 1000 and 2000 robots at Lambda = 500, p = 0.9",
    )
    p.add_argument("--seed", type=int, default=0, help="the world's and the run's seed (default 0)")
    p.add_argument("--json", action="store_true", help="print one JSON list, one object per point")
    p.add_argument(
        "--checkpoint",
        action="store_true",
        help="instead: a checkpoint's size, write and restore time, and its overhead on a "
        "run that checkpoints every 500 steps (docs/checkpoints.md)",
    )
    p.add_argument(
        "--env",
        action="store_true",
        help="instead: steps per second of the learning environment (epuck_swarm.envs) at 50 "
        "agents (Lambda = 100, p = 0.2 unless --size/--density/--robots) against a plain run "
        "of the same network (--algorithm evolved), side by side, and the overhead "
        "(docs/learning.md; needs the learn extra)",
    )
    p.add_argument(
        "--weights",
        default="",
        metavar="FILE",
        help="with --env: the network (evolve's best.npz; default the shipped forager)",
    )
    p.add_argument(
        "--webots-costs",
        action="store_true",
        help="instead: what the Webots emulation itself costs a robot per basic time step "
        "(greenlet switch, a step, a device read), CPU us (epuck_swarm.webots.costs)",
    )
    p.add_argument(
        "--time-mapping",
        action="store_true",
        help="instead: cells covered per source step on both backends, in the open, "
        "in a corridor and in the crowd at the nest (epuck_swarm.timemap)",
    )
    p.set_defaults(func=cmd_bench)


def _points(args) -> list[Point]:
    if args.backend not in BACKENDS:
        raise ConfigError("--backend", args.backend, ", ".join(BACKENDS))
    if args.warmup is None or args.warmup < 0:
        raise ConfigError("--warmup", args.warmup, "an integer >= 0")
    if args.ticks is not None and args.ticks < 1:
        raise ConfigError("--ticks", args.ticks, "an integer >= 1")
    if args.scaling:
        table = SCALING
    elif args.size is None and args.density is None and args.robots is None:
        table = STANDARD
    else:
        size = args.size if args.size is not None else 500
        density = args.density if args.density is not None else 0.2
        table = [(size, density, args.robots if args.robots is not None else size)]
    algorithm = args.algorithm
    if args.webots is not None:
        if algorithm not in ("naive", "webots"):
            raise ConfigError("--algorithm", algorithm, "webots, or nothing, with --webots")
        algorithm = "webots"
    per_step = 7 if args.backend == "continuous" else 1
    if algorithm == "webots":
        from ..webots.params import BASIC_TIME_STEP, ticks_per_step

        per_step = ticks_per_step(BASIC_TIME_STEP)
    steps = WINDOW_STEPS[args.backend] if args.ticks is None else -(-args.ticks // per_step)
    points = []
    for size, density, robots in table:
        if robots < 1:
            raise ConfigError("--robots", robots, "an integer >= 1")
        points.append(
            Point(
                args.backend,
                algorithm,
                size,
                density,
                robots,
                steps,
                args.warmup,
                webots=args.webots,
            )
        )
    return points


def cmd_bench(args) -> int:
    """Run the benchmark points and print them."""
    if args.time_mapping:
        return _time_mapping(args)
    if args.env:
        return _env(args)
    if args.webots_costs:
        return _webots_costs(args)
    points = _points(args)
    rows = []
    if not args.json:
        print(f"machine: {machine()}")
    for p in points:
        if args.checkpoint:
            row = checkpoint_point(p, args.seed)
            rows.append(row)
            if not args.json:
                print(
                    f"{p.backend:>10} {p.algorithm:>10} size {p.size:4d} p {p.density:4.2f} "
                    f"robots {p.robots:4d}: checkpoint {row['checkpoint_bytes'] / 1e6:.2f} MB, "
                    f"write {row['write_seconds']:.3f} s, restore {row['restore_seconds']:.3f} s; "
                    f"{row['seconds_per_step'] * 1e3:.1f} ms a step, overhead "
                    f"{row['overhead']:.2%} at every {row['overhead_at_every']} steps"
                )
            continue
        row = run_point(p, args.seed)
        rows.append(row)
        if not args.json:
            print(_line(row))
    if args.json:
        print_json(rows)
    return 0


def _line(row: dict) -> str:
    unit = "tick" if row["backend"] == "continuous" else "step"
    parts = ", ".join(f"{k[:-6]} {v:.0%}" for k, v in row.items() if k.endswith("_share"))
    floor = ""
    if row.get("overhead_ratio") is not None:
        floor = (
            f", {row['substeps_per_tick']} substeps x "
            f"{row['substep_seconds'] * 1e6:.0f} us, overhead_ratio "
            f"{row['overhead_ratio']:.2f}"
        )
    if row["floor_ratio"] is not None:
        floor += f", floor_ratio {row['floor_ratio']:.1f}"
    lo, hi = row["window_steps"]
    if row.get("realtime") is not None:
        floor += f", {row['realtime']:.1f}x real time ({row['realtime_cpu']:.1f}x per CPU second)"
    return (
        f"{row['backend']:>10} {row['algorithm']:>10} size {row['size']:4d} "
        f"p {row['density']:4.2f} robots {row['robots']:4d}: "
        f"{row['robot_ticks_per_s']:10,.0f} robot-{unit}s/s "
        f"({row['seconds_per_tick'] * 1e3:.2f} ms/{unit}{floor}; steps {lo}-{hi}; "
        f"{parts}; setup {row['setup_seconds']:.1f} s)"
    )


def _env(args) -> int:
    """Time the learning environment against a plain run (``--env``)."""
    try:
        from ..envs.speed import ENV_POINT, ENV_STEPS, env_point
    except ImportError as e:
        raise ConfigError("--env", True, f"the learn extra installed ({e})") from None
    if args.backend not in BACKENDS:
        raise ConfigError("--backend", args.backend, ", ".join(BACKENDS))
    if args.robots is not None and args.robots < 1:
        raise ConfigError("--robots", args.robots, "an integer >= 1")
    if args.warmup is None or args.warmup < 0:
        raise ConfigError("--warmup", args.warmup, "an integer >= 0")
    per_step = 7 if args.backend == "continuous" else 1
    row = env_point(
        backend=args.backend,
        size=args.size if args.size is not None else int(ENV_POINT["size"]),
        density=args.density if args.density is not None else float(ENV_POINT["density"]),
        robots=args.robots,
        steps=ENV_STEPS if args.ticks is None else -(-args.ticks // per_step),
        warmup=args.warmup if args.warmup != WARMUP_STEPS else 20,
        seed=args.seed,
        weights=args.weights,
    )
    if args.json:
        print_json([row])
        return 0
    print(f"machine: {machine()}")
    print(
        f"{row['backend']:>10} env size {row['size']} p {row['density']:.2f} agents "
        f"{row['agents']} ({row['action']} actions, {row['observation_size']} inputs): "
        f"{row['env_steps_per_s']:.1f} env steps/s ({row['agent_steps_per_s']:,.0f} "
        f"agent-steps/s); plain run of the same network {row['plain_steps_per_s']:.1f} "
        f"steps/s; env overhead {row['overhead']:+.1%} (best of {row['repeats']}, steps "
        f"{row['window_steps'][0]}-{row['window_steps'][1]}); the env's own work "
        f"{row['env_layer_share']:.1%} of its step, the plain run's controllers "
        f"{row['plain_controllers_share']:.1%} of its step"
    )
    return 0


def _webots_costs(args) -> int:
    """Print the Webots emulation's own costs per robot and basic step (``--webots-costs``)."""
    import tempfile

    from ..webots.costs import measure

    with tempfile.TemporaryDirectory() as tmp:
        costs = measure(tmp)
    if args.json:
        print_json(costs | {"machine": machine()})
        return 0
    print(f"machine: {machine()}")
    for name, us in costs.items():
        print(f"{name:>14}: {us:6.2f} us (CPU)")
    return 0


def _time_mapping(args) -> int:
    """Print cells per step per backend and situation (``--time-mapping``)."""
    from ..timemap import measure

    rows = measure()
    if args.json:
        print_json(rows)
        return 0
    print(f"machine: {machine()}")
    print(
        "cells covered per source step by robots that asked to move (open, corridor, "
        "nest); cells nearer home per step of a loaded robot in a half-full world (dense)"
    )
    print(f"{'backend':>26}  {'open':>6}  {'corridor':>8}  {'nest':>6}  {'dense':>6}  step")
    for r in rows:
        step = (
            ""
            if r["step_seconds"] is None and r["backend"] != "grid"
            else "one cell move"
            if r["backend"] == "grid"
            else f"{r['step_seconds']:.3f} s"
        )
        cells = "  ".join(
            f"{'-' if r[k] is None else format(r[k], '.2f'):>{w}}"
            for k, w in (("open", 6), ("corridor", 8), ("nest", 6), ("dense", 6))
        )
        print(f"{r['backend']:>26}  {cells}  {step}")
    return 0
