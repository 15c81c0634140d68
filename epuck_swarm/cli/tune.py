"""``epuck-swarm tune``: the best parameters of one configuration, resumable, on Optuna."""

from __future__ import annotations

import sys
from pathlib import Path

from ..errors import ConfigError
from .common import add_executor_flags, check_executor_args, print_json


def add_parser(sub) -> None:
    """Register the ``tune`` subcommand."""
    p = sub.add_parser(
        "tune",
        help="tune parameters of one configuration with Optuna (resumable)",
        description="Tune a study (TOML: the configuration, seeds, objective and a [search] "
        "table of ranges). Every trial is scored on the same seeds; each run is written as it "
        "lands and each trial as it finishes, so running the same command again continues "
        "the study. Writes DIR/best.toml (a scenario for 'epuck-swarm run'), "
        "DIR/trials.parquet and PNG plots. See docs/tuning.md.",
    )
    p.add_argument("study", type=Path, metavar="STUDY", help="a study file (.toml)")
    p.add_argument(
        "--out",
        type=Path,
        required=True,
        metavar="DIR",
        help="study directory (study.db, results/, best.toml, trials.parquet)",
    )
    p.add_argument(
        "--trials",
        type=int,
        metavar="N",
        help="finished trials the study should have (default: the file's 'trials'); "
        "a rerun with a larger N adds trials",
    )
    add_executor_flags(p, " and makes the trial sequence reproducible")
    p.set_defaults(func=cmd_tune)


def _check_args(args, study) -> int:
    check_executor_args(args)
    n = args.trials if args.trials is not None else study.trials
    if n is None:
        raise ConfigError("--trials", "missing", "an integer >= 1 (or 'trials' in the study)")
    if isinstance(n, bool) or n < 1:
        raise ConfigError("--trials", n, "an integer >= 1")
    return n


def cmd_tune(args) -> int:
    """Run the study; exit 1 if a trial failed in this invocation or none finished."""
    import platform
    import socket

    from ..tuning.study import load_study

    study = load_study(args.study)
    n_trials = _check_args(args, study)
    for warning in study.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    from ..sweep import default_workers
    from ..tuning.runner import Tuner  # imports optuna (about a second)

    chatty = not (args.quiet or args.json)
    bar = None
    state = {"default": None}

    def on_start(total: int, done: int) -> None:
        nonlocal bar
        from ..compiling import warm_up, watch

        say = None if args.quiet else (lambda m: print(f"note: {m}", file=sys.stderr))
        with watch(say):  # the directory is ours: the kernels compiled once, before any trial
            warm_up([study.spec()])
        if chatty:
            from tqdm import tqdm

            print(
                f"{args.study}: {total} trials planned, {done} already done; each on seeds "
                f"{list(study.seeds)}",
                file=sys.stderr,
            )
            bar = tqdm(
                total=total,
                initial=min(done, total),
                desc="tune",
                unit="trial",
                file=sys.stderr,
                dynamic_ncols=True,
                mininterval=0.5,
                smoothing=0.1,
            )

    def on_default(value) -> None:
        state["default"] = value
        if bar:
            bar.set_postfix_str(f"defaults={_fmt(value)}")

    def on_trial(trial: dict, best: dict | None) -> None:
        if bar:
            if trial["state"] != "COMPLETE":
                bar.write(f"trial {trial['number']} failed", file=sys.stderr)
            bar.update(1)
            text = f"best={_fmt(best['value'])} (trial {best['number']})" if best else "best=-"
            bar.set_postfix_str(f"{text} defaults={_fmt(state['default'])}")

    tuner = Tuner(
        study,
        args.out,
        n_trials,
        workers=args.workers or default_workers(),
        scheduler=args.scheduler,
        source=args.study,
        on_start=on_start,
        on_trial=on_trial,
        on_default=on_default,
    )
    try:
        s = tuner.run()
    finally:
        if bar:
            bar.close()
    best = s.best
    if args.json:
        print_json(
            {
                "study": str(args.study),
                "out": str(args.out),
                "objective": study.objective.text(),
                "direction": "maximize",
                "sampler": study.sampler,
                "seed": study.seed,
                "seeds": list(study.seeds),
                "best_value": best["value"] if best else None,
                "best_params": best["params"] if best else None,
                "best_trial": best["number"] if best else None,
                "default_value": s.default_value,
                "default_params": s.defaults,
                "trials": s.trials,
                "n_trials": n_trials,
                "complete": s.complete,
                "failed": s.failed_now,
                "executed_runs": s.executed,
                "cached_runs": s.cached,
                "wall_seconds": s.wall_seconds,
                "mode": s.mode,
                "workers": s.workers,
                "machine": {
                    "host": socket.gethostname(),
                    "cpus": default_workers(),
                    "python": platform.python_version(),
                },
                "files": s.files,
                "notes": list(s.notes),
            }
        )
    elif not args.quiet:
        for note in s.notes:
            print(f"note: {note}", file=sys.stderr)
        print(
            f"{s.complete} trials done ({s.executed} runs executed now, {s.cached} reused) "
            f"in {s.wall_seconds:.1f} s ({s.mode})"
        )
        print(
            f"defaults: {study.objective.text()} = {_fmt(s.default_value)} on seeds "
            f"{list(study.seeds)}"
        )
        if best:
            params = ", ".join(f"{k} = {v}" for k, v in best["params"].items())
            print(f"best: {_fmt(best['value'])} (trial {best['number']}): {params}")
            print(
                f"best scenario: {s.files['best']}; score it on fresh seeds with "
                f"epuck-swarm run {s.files['best']} --seed 1000 --runs 30"
            )
    return 1 if s.failed_now or not best else 0


def _fmt(x) -> str:
    return "n/a" if x is None else f"{x:.4f}"
