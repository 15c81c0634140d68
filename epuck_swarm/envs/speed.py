"""What the environment layer costs: env steps against a plain run of the same controller.

``epuck-swarm bench --env`` times, in one sitting and on one world and seed, two ways of
running the same network over the same swarm:

- the plain run: a :class:`~epuck_swarm.trial.Trial` of ``--algorithm evolved`` stepped
  as ``run`` steps it (each robot's controller encodes its Perception and runs the
  network on it);
- the environment: :class:`~epuck_swarm.envs.foraging.ForagingEnv` stepped with the
  network's actions for the observations it returned, the network run once over the
  stacked observations (as a learner's batched policy would be).

Neither has observers (no recorder), so the difference is the environment's own work:
observations as arrays and dicts, actions decoded from arrays, rewards and episode flags. On a
shared machine the two rates move with its load; the row also gives, measured inside each
process, the share of a plain step spent in the controllers and the share of an env step spent
outside the trial, which the load moves far less.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..bench import machine
from ..runspec import RunSpec

#: The standard point: 50 robots (c = 0.5 on Lambda = 100), p = 0.2, continuous.
ENV_POINT: dict[str, float] = {"size": 100, "density": 0.2, "swarm_density": 0.5}
#: Untimed steps first (the swarm leaves the nest), then the timed window.
ENV_WARMUP, ENV_STEPS = 20, 100


def env_point(
    backend: str = "continuous",
    size: int = 100,
    density: float = 0.2,
    robots: int | None = None,
    steps: int = ENV_STEPS,
    warmup: int = ENV_WARMUP,
    seed: int = 0,
    weights: str = "",
    repeats: int = 2,
) -> dict[str, Any]:
    """Time the plain run and the environment alternately, ``repeats`` times each.

    The fastest of the repeats of each is kept (the machine's other load only ever adds
    time); the row gives both rates and the overhead, env time over plain time minus 1.
    """
    from epuck_swarm.controllers.evolved import network

    from ..plan import resolve
    from ..trial import Trial, paced_collector
    from .foraging import ForagingEnv

    c = ENV_POINT["swarm_density"] if robots is None else robots / size
    run: dict[str, Any] = dict(
        backend=backend, size=size, density=density, swarm_density=c, steps=10**9
    )
    params = {"evolved": {"weights": weights}} if weights else {}
    spec = RunSpec(algorithm="evolved", params=params, **run)
    net = network(weights)
    enc = net.encoding
    shares: dict[str, list[float]] = {"controllers": [], "layer": []}

    def plain() -> float:
        trial = Trial.build(spec, seed)
        trial.start()
        for _ in range(warmup):
            trial.step()
        c0 = trial.controller_seconds
        t0 = time.perf_counter()
        for _ in range(steps):
            trial.step()
        wall = time.perf_counter() - t0
        shares["controllers"].append((trial.controller_seconds - c0) / wall)
        return wall

    def env() -> float:
        e = ForagingEnv(
            action=net.form,
            blocks=enc.blocks,
            proximity=enc.proximity,
            camera_slots=enc.camera_slots,
            message_slots=enc.message_slots,
            flat=True,
            **run,
        )
        obs, _ = e.reset(seed=seed)

        def one() -> None:
            nonlocal obs
            names = list(obs)
            acts = net(np.stack([obs[a] for a in names]))
            obs = e.step(dict(zip(names, acts, strict=True)))[0]

        for _ in range(warmup):
            one()
        inside = e.trial_seconds
        t0 = time.perf_counter()
        for _ in range(steps):
            one()
        wall = time.perf_counter() - t0
        shares["layer"].append(1.0 - (e.trial_seconds - inside) / wall)
        return wall

    with paced_collector():
        times: dict[str, list[float]] = {"plain": [], "env": []}
        for _ in range(repeats):
            times["plain"].append(plain())
            times["env"].append(env())
    best = {k: min(v) for k, v in times.items()}
    n = resolve(spec, seed).n_robots
    return {
        "backend": backend,
        "size": size,
        "density": density,
        "agents": n,
        "steps": steps,
        "window_steps": [warmup, warmup + steps],
        "action": net.form,
        "observation_size": enc.size,
        "env_steps_per_s": steps / best["env"],
        "agent_steps_per_s": n * steps / best["env"],
        "plain_steps_per_s": steps / best["plain"],
        "overhead": best["env"] / best["plain"] - 1.0,
        # in-process splits, which the machine's other load barely moves: the plain run's
        # controllers (each robot's encoding and network) and the env's own work (observations,
        # actions, rewards, the stacked network) as shares of their steps
        "plain_controllers_share": float(np.median(shares["controllers"])),
        "env_layer_share": float(np.median(shares["layer"])),
        "repeats": repeats,
        "machine": machine(),
    }
