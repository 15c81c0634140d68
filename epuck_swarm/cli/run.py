"""``epuck-swarm run``: one or more trials of one configuration."""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from ..crash import TrialCrashed, describe, write_report
from ..errors import ConfigError
from ..webots.errors import WebotsFault
from .common import (
    FLAG_KEYS,
    add_spec_flags,
    check_output_dir,
    check_output_file,
    print_json,
    progress_bar,
    seeds_for,
    spec_from_args,
)

# The engine, numpy and the observers are imported by the functions that use them, not
# here: building the parser (``--help``, or any other subcommand) must stay cheap.
if TYPE_CHECKING:
    from ..frames import FrameObserver
    from ..trial import Observer, TrialResult
    from ..viz import RerunSession


def add_parser(sub) -> None:
    """Register the ``run`` subcommand."""
    p = sub.add_parser(
        "run",
        help="run trials of one configuration",
        description="Run trials. SOURCE may be a scenario file (.toml) or a world file "
        "(epuck-swarm world generate); flags override what a scenario sets. A world file "
        "sets Lambda, p, r and the distribution: a flag against them is an error.",
    )
    p.add_argument(
        "source",
        nargs="?",
        metavar="SOURCE",
        help="a scenario (.toml) or world file; default: generate from the flags",
    )
    add_spec_flags(p)
    g = p.add_argument_group("runs and output")
    g.add_argument(
        "--seed", type=int, help="seed of the first run; run i uses seed + i (default 0)"
    )
    g.add_argument("--runs", type=int, help="independent runs (default 1)")
    g.add_argument(
        "--out",
        type=Path,
        metavar="FILE.parquet",
        help="write one Parquet row per run (written after each run, atomically)",
    )
    g.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    g.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    v = p.add_argument_group('watching a run (the viz extra: pip install "epuck-swarm[viz]")')
    v.add_argument(
        "--rerun",
        metavar="spawn|serve|save=PATH.rrd",
        help="one Rerun recording per run, named by configuration and seed: spawn the native "
        "viewer, serve the web viewer (until Ctrl-C), or save to PATH.rrd (with --runs N > 1, "
        "one file per run: PATH-seed<seed>.rrd)",
    )
    v.add_argument(
        "--rerun-detail",
        action="store_true",
        help="also show proximity rays, camera fields, dance broadcasts and site vectors",
    )
    v.add_argument(
        "--rerun-every",
        type=int,
        default=1,
        metavar="K",
        help="log the robots every K steps (default 1; items and time series are exact)",
    )
    f = p.add_argument_group(
        "pictures of a run (matplotlib; an MP4 needs the movie extra: pip "
        'install "epuck-swarm[movie]")'
    )
    f.add_argument(
        "--frames",
        type=Path,
        metavar="DIR",
        help="write the arena as DIR/step_<t>.png at step 0, every --frame-every steps and at "
        "the last step (with --runs N > 1, DIR/seed<seed>/; older step_*.png there are replaced)",
    )
    f.add_argument(
        "--frame-every",
        type=int,
        default=10,
        metavar="K",
        help="a frame every K steps, for --frames and --movie (default 10)",
    )
    f.add_argument(
        "--movie",
        type=Path,
        metavar="FILE.gif|FILE.mp4",
        help="write the frames as a movie: a GIF needs nothing more, an MP4 imageio and "
        "imageio-ffmpeg (with --runs N > 1, one file per run: FILE-seed<seed>.gif)",
    )
    f.add_argument(
        "--movie-fps",
        type=float,
        default=10.0,
        metavar="FPS",
        help="movie frames per second (default 10)",
    )
    f.add_argument(
        "--frame-width",
        type=int,
        default=640,
        metavar="PIXELS",
        help="frame width in pixels, rounded to a multiple of 16; the height is 1.2 times it "
        "(default 640)",
    )
    f.add_argument(
        "--frame-detail",
        action="store_true",
        help="also draw the proximity rays (full range) and the camera fields",
    )
    c = p.add_argument_group("checkpoints (one run at a time; docs/checkpoints.md)")
    c.add_argument(
        "--checkpoint-every",
        type=int,
        metavar="K",
        help="write DIR/step_<t>.ckpt every K steps (atomically; the last two are kept)",
    )
    c.add_argument("--checkpoint", type=Path, metavar="DIR", help="the checkpoint directory")
    c.add_argument(
        "--resume",
        type=Path,
        metavar="FILE",
        help="continue the run of checkpoint FILE to its configured end, as it would have gone",
    )
    c.add_argument(
        "--from",
        dest="branch",
        type=Path,
        metavar="FILE",
        help="start from checkpoint FILE with changed faults, noise or --steps (--param "
        "faults.destroy_fraction=0.3): a branch of its run",
    )
    p.add_argument("--demo", action="store_true", help=argparse.SUPPRESS)
    p.set_defaults(func=cmd_run)


def _source(args) -> tuple[dict, int | None, int | None, str, str]:
    """Scenario keys, seed, runs, a description and the file's name from SOURCE (or the demo)."""
    from epuck_swarm.worlds.scenario import SCENARIO_DIR, load_scenario

    src = args.source
    if args.demo and src is None:
        src = str(SCENARIO_DIR / "demo.toml")
    if src is None:
        return {}, None, None, "", ""
    path = Path(src)
    if path.suffix.lower() == ".toml":
        sc = load_scenario(path)
        return sc.spec, sc.seed, sc.runs, sc.description, sc.name
    if not path.is_file():
        raise ConfigError("SOURCE", src, "an existing scenario (.toml) or world file")
    return {"world": str(path)}, None, None, f"world file {path}", path.name


def _mean(values: list[float]) -> float:
    import numpy as np

    finite = [v for v in values if not math.isnan(v)]
    return float(np.mean(finite)) if finite else float("nan")


#: Motion totals (epuck_swarm.motion) that ``run --json`` also gives as means over runs.
MOTION_MEANS = ("stuck_share", "pickups_per_robot_step", "failed_grips", "round_trip_steps")


def motion_means(results: list[TrialResult]) -> dict[str, float]:
    """Means over runs of the motion totals in :data:`MOTION_MEANS` and the algorithm's own.

    The algorithm's are the totals its ``ControllerSpec.measures`` declares (the honey bee's
    dances and recruits).
    """
    out = {k: _mean([float(r.motion[k]) for r in results]) for k in MOTION_MEANS}
    for k in results[0].measures:
        out[k] = _mean([float(r.measures[k]) for r in results])
    return out


def mean_series(results: list[TrialResult]) -> dict[str, list]:
    """The time series averaged over runs (all runs share the sample times)."""
    import numpy as np

    keys = ["t", "E_P", "E_NP", "tau", "stuck_share"]
    out: dict[str, list] = {"t": list(results[0].series["t"])}
    for k in keys[1:]:
        arr = np.array([r.series[k] for r in results], dtype=float)
        with np.errstate(all="ignore"):
            out[k] = [None if np.isnan(c).all() else float(np.nanmean(c)) for c in arr.T]
    return out


#: The flags that say what to run, which a resumed run takes from its checkpoint.
_SPEC_FLAGS = ("source", *FLAG_KEYS, "world_file", "seed", "runs")


def _checkpoint_args(args):
    """Where a run starts and how it checkpoints: ``(checkpoint, branch spec, every, DIR)``.

    A fresh run has no checkpoint (None) and checkpoints as its flags say. A resumed run
    writes on at the cadence its checkpoint records (a continuous run rebuilds at each
    checkpoint, so only the same steps give the same run), into the checkpoint's own
    directory unless ``--checkpoint DIR`` says otherwise.
    """
    every, directory = args.checkpoint_every, args.checkpoint
    if every is not None and every < 1:
        raise ConfigError("--checkpoint-every", every, "an integer >= 1 (steps)")
    if args.resume is not None and args.branch is not None:
        raise ConfigError("--from", str(args.branch), "given without --resume")
    start = args.resume if args.resume is not None else args.branch
    ck = branch = None
    if start is not None:
        ck, branch = _start_of(args, start)
    if ck is not None and branch is None and ck.every:  # --resume: the run's own cadence
        if every is not None and every != ck.every:
            raise ConfigError(
                "--checkpoint-every",
                every,
                f"{ck.every}, the cadence {ck.path.name} was written at (a resumed run "
                "rebuilds at the same steps as its run), or nothing",
            )
        return ck, None, ck.every, directory if directory is not None else ck.path.parent
    if (every is None) != (directory is None):
        given = "--checkpoint-every" if every is not None else "--checkpoint"
        raise ConfigError(
            given,
            every if every is not None else str(directory),
            "given with --checkpoint-every K and --checkpoint DIR together",
        )
    return ck, branch, every or 0, directory


def _start_of(args, start: Path):
    """The checkpoint of ``--resume`` or ``--from`` and, for ``--from``, the branch's spec."""
    from .. import branch as branching
    from .. import checkpoint
    from ..runspec import params_from_text

    flag = "--resume" if args.resume is not None else "--from"
    allowed = () if flag == "--resume" else ("steps",)
    for name in _SPEC_FLAGS:
        if name not in allowed and getattr(args, name, None) not in (None, False):
            raise ConfigError(
                f"--{name.replace('_', '-')}" if name != "source" else "SOURCE",
                getattr(args, name),
                f"not given with {flag} (the run's configuration is the checkpoint's"
                + ("; --from changes faults, noise and --steps)" if flag == "--resume" else ")"),
            )
    ck = checkpoint.load(start, flag)
    if flag == "--resume":
        if args.param:
            raise ConfigError("--param", args.param[0], "not given with --resume; use --from")
        return ck, None
    return ck, branching.branch_spec(ck, params_from_text(args.param or []), args.steps)


def cmd_run(args) -> int:
    """Run the trials, print and write the results."""
    from ..plan import resolve

    ck, branch, every, checkpoints = _checkpoint_args(args)
    if ck is not None:
        base: dict = {}
        description = ""
        spec = branch if branch is not None else ck.spec()
        seeds = [int(ck.header["seed"])]
    else:
        base, file_seed, file_runs, description, name = _source(args)
        spec = spec_from_args(args, base, where=name)
        seed = args.seed if args.seed is not None else (file_seed if file_seed is not None else 0)
        runs = args.runs if args.runs is not None else (file_runs if file_runs is not None else 1)
        seeds = seeds_for(seed, runs)
    if checkpoints is not None and len(seeds) > 1:
        raise ConfigError("--checkpoint", str(checkpoints), "one run (--runs 1)")
    if every and not _checkpointable(spec.algorithm):
        raise ConfigError(
            "--checkpoint-every",
            every,
            f"nothing with --algorithm {spec.algorithm} (a running script cannot be saved)",
        )
    # The first run's plan, before any output: a bad world file, a flag against it or a
    # swarm too large for it fails here.
    plans = {seeds[0]: resolve(spec, seeds[0])} if ck is None else {}
    for note in plans[seeds[0]].notes if plans and not args.quiet else ():
        print(f"note: {note}", file=sys.stderr)
    # Every output path before any step: a run must not end in a file it cannot write.
    if args.out:
        check_output_file(args.out)
    if checkpoints is not None and args.checkpoint is not None:
        check_output_dir(checkpoints, "--checkpoint")
    elif checkpoints is not None:  # a resumed run writes on beside its checkpoint
        try:
            check_output_dir(checkpoints, "--resume")
        except ConfigError as e:
            raise ConfigError(
                "--resume", str(args.resume), f"{e.allowed}; or give --checkpoint DIR"
            ) from None
    rerun = args.rerun or ""
    if rerun.startswith("save=") and rerun.lower().endswith(".rrd"):
        check_output_file(Path(rerun[len("save=") :]), "--rerun")
    chatty = not (args.quiet or args.json)
    pictures = _pictures(args, spec)
    viewer = _viewer(args, len(seeds))
    if chatty and description:
        print(description, file=sys.stderr)
    done = ck.t if ck is not None else 0
    bar = progress_bar(spec.steps * len(seeds) - done, f"{spec.algorithm}/{spec.backend}", chatty)
    t0 = time.perf_counter()
    results: list[TrialResult] = []
    rows = []
    painters: list[FrameObserver] = []
    try:
        with watching_compiles(bar, args.quiet):
            for s in seeds:
                observers: list[Observer] = [viewer.observer()] if viewer else []
                if pictures:
                    from ..frames import FrameObserver

                    painters.append(FrameObserver(pictures, len(seeds)))
                    observers.append(painters[-1])
                plan = plans.pop(s, None) or (resolve(spec, s) if ck is None else None)
                r = _run_reported(spec, s, observers, bar, args, ck, plan, (every, checkpoints))
                results.append(r)
                if args.out:
                    from ..results import to_row, write_parquet  # pandas: only for --out

                    rows.append(to_row(r))
                    write_parquet(rows, args.out)
    finally:
        if bar:
            bar.close()
    wall = time.perf_counter() - t0
    summary = {
        "algorithm": spec.algorithm,
        "backend": spec.backend,
        "seeds": seeds,
        "E_P": _mean([r.E_P for r in results]),
        "E_NP": _mean([r.E_NP for r in results]),
        **motion_means(results),
        "runs": [r.final() for r in results],
        "series": mean_series(results),
        "config": results[0].config,
        "step_seconds": results[0].step_seconds,
        "time_mapping": _mapping(results[0]),
        "wall_seconds": wall,
        "out": str(args.out) if args.out else None,
        **picture_summary(painters),
    }
    if args.json:
        print_json(summary)
    elif not args.quiet:
        _print_summary(summary, results)
    if viewer:
        viewer.wait()
    return 0


def watching_compiles(bar, quiet: bool):
    """:func:`epuck_swarm.compiling.watch` for a command's runs: a note, and a bar paused."""
    from ..compiling import watch

    def say(line: str) -> None:
        (bar.write if bar else print)(f"note: {line}", file=sys.stderr)

    return watch(None if quiet else say, bar.unpause if bar else None)


def _checkpointable(algorithm: str) -> bool:
    from .. import registry

    return registry.get(algorithm).checkpoints


def _run_reported(
    spec, seed: int, observers: list[Observer], bar, args, ck, plan, checkpointing
) -> TrialResult:
    """One trial (fresh, resumed or branched); an unexpected error becomes a crash report."""
    from ..webots.runtime import quiet

    try:
        with quiet(args.quiet):
            return _run_trial(spec, observers, bar, ck, plan, checkpointing)
    except (ConfigError, KeyboardInterrupt, WebotsFault):
        raise
    except Exception as e:  # noqa: BLE001  (a bug in a trial: report it, do not dump it)
        context = {"command": "run", "seed": seed, "config": spec.resolved()}
        raise TrialCrashed(seed, describe(spec), write_report(e, context), e) from e


def _run_trial(spec, observers: list[Observer], bar, ck, plan, checkpointing) -> TrialResult:
    from ..trial import Trial

    if ck is None:
        trial = Trial.build(plan, observers=observers)
    else:
        from .. import checkpoint

        trial = checkpoint.restore(ck, observers, spec)
    every, checkpoints = checkpointing
    return trial.run(
        progress=bar.update if bar else None,
        checkpoint_every=every,
        checkpoints=checkpoints,
    )


def _pictures(args, spec):
    """The checked ``--frames`` / ``--movie`` options, or None when no picture is asked for."""
    if not (args.frames or args.movie):
        return None  # without importing the pictures' modules
    from ..frames import FrameOptions

    options = FrameOptions(
        frames=args.frames,
        every=args.frame_every,
        movie=args.movie,
        fps=args.movie_fps,
        width=args.frame_width,
        detail=args.frame_detail,
    )
    if not options.active:
        return None
    options.check(spec)
    return options


def picture_summary(painters: list[FrameObserver]) -> dict:
    """Where the frames and movies went, and what painting them cost (empty without any)."""
    if not painters:
        return {}
    return {
        "frames": [str(p.directory) for p in painters if p.directory is not None],
        "frame_count": sum(len(p.written) for p in painters),
        "frames_painted": sum(p.painted for p in painters),
        "movies": [str(p.movie.path) for p in painters if p.movie is not None],
        "render_seconds": sum(p.render_seconds for p in painters),
    }


def _viewer(args, runs: int) -> RerunSession | None:
    """The Rerun session of ``--rerun`` (rerun imported only then), or None."""
    if args.rerun is None:
        return None
    from ..viz import RerunSession

    return RerunSession(args.rerun, detail=args.rerun_detail, every=args.rerun_every, runs=runs)


def _mapping(r: TrialResult) -> str:
    from ..timemap import describe_step

    return describe_step(r.backend, r.step_seconds, r.config)


def _print_summary(s: dict, results: list[TrialResult]) -> None:
    cfg = s["config"]
    print(
        f"{s['algorithm']} on {s['backend']}: Lambda={cfg['size']} p={cfg['density']} "
        f"r={cfg['ratio']} {cfg['distribution']} tau0={cfg['tau']} c={cfg['swarm_density']} "
        f"({results[0].n_robots} robots), {cfg['steps']} steps, "
        f"sensors {cfg['sensors']['model']}"
    )
    print(f"time mapping: {s['time_mapping']}")
    for r in results:
        print(
            f"  seed {r.seed}: E_P = {_fmt(r.E_P)} ({r.delivered_P}/{r.items_P} P), "
            f"E_NP = {_fmt(r.E_NP)} ({r.delivered_NP}/{r.items_NP} NP), "
            f"{r.wall_seconds:.1f} s"
        )
    print(
        f"mean over {len(results)} run(s): E_P = {_fmt(s['E_P'])}, E_NP = {_fmt(s['E_NP'])}; "
        f"wall {s['wall_seconds']:.1f} s"
    )
    if s["out"]:
        print(f"results: {s['out']}")
    if s.get("frames"):
        print(f"frames: {', '.join(s['frames'])} ({s['frame_count']} PNG files)")
    if s.get("movies"):
        print(f"movie: {', '.join(s['movies'])}")


def _fmt(x: float) -> str:
    return "n/a (no items)" if math.isnan(x) else f"{x:.3f}"
