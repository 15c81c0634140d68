"""The foraging task as a PettingZoo ``ParallelEnv``: a Trial stepped with the agents' actions.

The environment adds no physics and no sensing of its own. ``reset(seed=s)`` builds the
trial ``Trial.build(spec, s)`` that ``epuck-swarm run --seed s`` builds; each ``step``
carries out the agents' actions (``Trial.apply``) and senses (``Trial.sense``), and the
observations are those Perceptions through :class:`~epuck_swarm.observation.Encoding`, the
mapping the evolved controller uses too.

Agents:
    ``robot_0`` ... ``robot_{n-1}``, the swarm's robots (n = round(c Lambda) as in a run),
    or the ``learners`` among them; the other robots are then driven by the run's
    ``algorithm``, each by its own controller (the per-robot path of a step).

Observations:
    per agent, the robot's own senses: a ``Dict`` space of one ``Box`` per block of the
    encoding (proximity, proximity kinds, camera detections, gripper, sink beacons, the
    carried item's beacon, carried item, path integration, messages heard), or with
    ``flat=True`` one ``Box`` of the blocks end to end (``epuck_swarm.observation``
    documents every element).

Actions:
    per agent, a ``Box``: ``action="wheels"`` (the default): left and right wheel speeds in
    rad/s, grip P, grip NP, release (flags on above 0.5), continuous backend only;
    ``action="heading"``: a bearing, a speed, avoid, grip P, grip NP, release, the form the
    built-in controllers use, on either backend. An agent left out of the actions stands
    still.

Rewards:
    per agent, ``reward_P`` per P item and ``reward_NP`` per NP item it delivered to its
    sink this step; with ``shared_reward=True`` every agent gets the team's total.

Episode end:
    truncation of every agent at the run's ``steps``; termination of a robot destroyed by
    fault injection (``faults.*`` parameters).

Rendering:
    ``render_mode="rgb_array"``: ``render()`` returns the frame the run's pictures
    (``run --frames``) would show, drawn by :mod:`epuck_swarm.frames`.

Version history:
    v0: the first version.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from .. import registry
from ..contract import STOP, Action, Kind, Perception
from ..errors import ConfigError
from ..observation import BLOCKS, Encoding, action_bounds, decode_many, max_wheel_speed
from ..plan import resolve
from ..runspec import RunSpec
from ..seeding import MAX_SEED, check_seed
from ..trial import Trial

#: The environment's name (PettingZoo's ``metadata["name"]``).
NAME = "epuck_foraging_v0"
_P, _NP = int(Kind.P), int(Kind.NP)


class Learner:
    """The controller slot of a robot driven from outside (seen by observers only)."""

    state = "learner"
    role = "learner"

    def __init__(self, item_type: Kind):
        self.item_type = item_type

    def act(self, p: Perception) -> Action:  # pragma: no cover - never asked
        """Never called: the environment's agent decides."""
        return STOP


def run_config(scenario: str | Path | None, run: Mapping[str, Any]) -> tuple[RunSpec, int | None]:
    """The RunSpec of a scenario file and/or run keywords, and the file's seed.

    Keywords override the file's keys, as flags override a scenario file on the command line.
    """
    kw: dict[str, Any] = {}
    seed = None
    if scenario is not None:
        from epuck_swarm.worlds.scenario import load_scenario

        sc = load_scenario(scenario)
        kw, seed = dict(sc.spec), sc.seed
    params = {k: dict(v) for k, v in kw.pop("params", {}).items()}
    for section, values in dict(run.get("params", {})).items():
        params.setdefault(section, {}).update(values)
    kw.update({k: v for k, v in run.items() if k != "params"})
    try:
        return RunSpec(**kw, params=params), seed
    except TypeError as e:  # an unknown keyword
        raise ConfigError("parallel_env", str(e).split("got ")[-1], "RunSpec fields") from None


class ForagingEnv(ParallelEnv):
    """The foraging task, every robot (or each of ``learners``) an agent.

    Args:
        scenario: a scenario file (``worlds/*.toml``, as ``epuck-swarm run FILE`` takes).
        render_mode: None or ``"rgb_array"``.
        action: ``wheels`` or ``heading``.
        proximity: ``normalised`` or ``raw`` (the e-puck's counts with ``sensors.model =
            epuck``).
        blocks: the observation blocks (``epuck_swarm.observation.BLOCKS``).
        camera_slots: camera detections per observation.
        message_slots: messages per observation.
        flat: one ``Box`` per observation instead of a ``Dict`` of blocks.
        reward_P: reward per P item delivered.
        reward_NP: reward per NP item delivered.
        shared_reward: every agent gets the team's reward.
        learners: the robots that are agents (indices); None: all of them.
        render_width: frame width in pixels.
        run: RunSpec fields (``algorithm``, ``backend``, ``size``, ``steps``, ``params``,
            ...), over the scenario's; ``algorithm`` drives the robots that are not agents.
    """

    metadata = {
        "name": NAME,
        "render_modes": ["rgb_array"],
        "render_fps": 10,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        scenario: str | Path | None = None,
        *,
        render_mode: str | None = None,
        action: str = "wheels",
        proximity: str = "normalised",
        blocks: Sequence[str] = BLOCKS,
        camera_slots: int = 4,
        message_slots: int = 2,
        flat: bool = False,
        reward_P: float = 1.0,
        reward_NP: float = 1.0,
        shared_reward: bool = False,
        learners: Sequence[int] | None = None,
        render_width: int = 480,
        **run: Any,
    ):
        self.spec, self._file_seed = run_config(scenario, run)
        if render_mode not in (None, "rgb_array"):
            raise ConfigError("render_mode", render_mode, "None, rgb_array")
        if action == "wheels" and self.spec.backend != "continuous":
            raise ConfigError(
                "action", action, "heading on the grid backend (wheels drive the continuous body)"
            )
        self.render_mode = render_mode
        self.render_width = render_width
        self.form = action
        engine = self.spec.engine()
        self.encoding = Encoding.of(
            engine,
            blocks=tuple(blocks),
            proximity=proximity,
            camera_slots=camera_slots,
            message_slots=message_slots,
        )
        self.flat = bool(flat)
        self.reward_P, self.reward_NP = float(reward_P), float(reward_NP)
        self.shared_reward = bool(shared_reward)
        n = resolve(self.spec, self._file_seed or 0).n_robots  # the swarm a run of it has
        self.n_robots = n
        ids = list(range(n)) if learners is None else sorted({int(i) for i in learners})
        if not ids or ids[0] < 0 or ids[-1] >= n:
            raise ConfigError("learners", list(learners or ()), f"robot indices in [0, {n})")
        self.learners = ids
        if len(ids) < n and getattr(registry.get(self.spec.algorithm), "decides", "step") != "step":
            raise ConfigError(
                "algorithm",
                self.spec.algorithm,
                "a controller that decides once a step, for the robots that are not agents",
            )
        self.possible_agents = [f"robot_{i}" for i in ids]
        self.agents: list[str] = []
        self._index = {a: i for a, i in zip(self.possible_agents, ids, strict=True)}
        self._learner = np.zeros(n, dtype=bool)
        self._learner[ids] = True
        self._obs_space = self._observation_space()
        low, high = action_bounds(action, max_wheel_speed(engine))
        self._act_space = spaces.Box(low, high, dtype=np.float32)
        self._slices = self.encoding.slices()
        self._shapes = self.encoding.shapes()
        self.trial: Trial | None = None
        self._perceptions: list[Perception | None] = []
        self._painter: Any = None
        self._seeds: np.random.Generator | None = None
        self.seed_used: int | None = None
        #: Seconds spent inside the trial (``apply`` and ``sense``): the rest of a step's
        #: time is the environment's own work (``epuck-swarm bench --env``).
        self.trial_seconds = 0.0

    # --- spaces --------------------------------------------------------------------------

    def _observation_space(self) -> spaces.Space:
        bounds = self.encoding.bounds()
        if self.flat:
            low = np.concatenate([lo.ravel() for lo, _ in bounds.values()])
            high = np.concatenate([hi.ravel() for _, hi in bounds.values()])
            return spaces.Box(low, high, dtype=np.float32)
        return spaces.Dict(
            {name: spaces.Box(lo, hi, dtype=np.float32) for name, (lo, hi) in bounds.items()}
        )

    @functools.cache  # noqa: B019  (the same object per agent, as required)
    def observation_space(self, agent: str) -> spaces.Space:
        """The agent's observation space (the same object every call)."""
        return self._obs_space

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> spaces.Space:
        """The agent's action space (the same object every call)."""
        return self._act_space

    # --- episode -------------------------------------------------------------------------

    def reset(self, seed: int | None = None, options: dict | None = None):
        """Start the run of ``seed`` (the same run ``epuck-swarm run --seed`` gives).

        Without a seed: the scenario file's seed on the first reset if it has one, else one
        drawn from the operating system's entropy; after that, the next seed drawn from a
        generator seeded by the last one given, so a seeded sequence of episodes repeats.
        """
        if seed is not None:
            run_seed = check_seed(seed, "seed")
            self._seeds = np.random.Generator(np.random.PCG64([run_seed, 7]))
        elif self._seeds is None:
            base = self._file_seed
            if base is None:
                base = int(np.random.SeedSequence().generate_state(2, np.uint64)[0] >> 1)
            run_seed = base
            self._seeds = np.random.Generator(np.random.PCG64([run_seed, 7]))
        else:
            run_seed = int(self._seeds.integers(0, MAX_SEED))
        self.seed_used = run_seed
        trial = Trial.build(self.spec, run_seed)
        for i in self.learners:
            trial.controllers[i] = Learner(trial.controllers[i].item_type)
        trial.start()
        self.trial = trial
        self.agents = list(self.possible_agents)
        self._close_painter()
        self._perceptions = trial.sense()
        obs = self._observations(self._perceptions)
        return obs, {a: {} for a in self.agents}

    def step(self, actions: Mapping[str, Any]):
        """Carry out the agents' actions for one step (robots not agents decide themselves)."""
        trial = self.trial
        if trial is None:
            raise RuntimeError("step() before reset()")
        backend = trial.backend
        acts = self._actions(actions)
        before = np.array(backend.carried(), copy=True)
        delivered0 = dict(backend.ledger.delivered)
        t0 = time.perf_counter()
        trial.apply(acts)
        t1 = time.perf_counter()
        after = np.asarray(backend.carried())
        gone = np.asarray(backend.disabled)
        credit = self._deliveries(acts, before, after, gone, delivered0)
        truncated = trial.t >= self.spec.steps
        live = self.agents
        if self.shared_reward:
            team = float(credit[self._learner].sum())
            rewards = dict.fromkeys(live, team)
        else:
            rewards = {a: float(credit[self._index[a]]) for a in live}
        terminations = {a: bool(gone[self._index[a]]) for a in live}
        truncations = dict.fromkeys(live, truncated)
        t2 = time.perf_counter()
        self._perceptions = trial.sense() if not truncated else self._perceptions
        self.trial_seconds += (t1 - t0) + (time.perf_counter() - t2)
        obs = self._observations(self._perceptions, live)
        infos: dict[str, dict] = {a: {} for a in live}
        if truncated:
            led = backend.ledger
            final = {"E_P": led.efficiency(Kind.P), "E_NP": led.efficiency(Kind.NP)}
            infos = {a: dict(final) for a in live}
            trial.finish()
            self.agents = []
        else:
            self.agents = [a for a in live if not terminations[a]]
        return obs, rewards, terminations, truncations, infos

    # --- conversions ---------------------------------------------------------------------

    def _observations(
        self, perceptions: Sequence[Perception | None], agents: Sequence[str] | None = None
    ) -> dict[str, Any]:
        agents = self.agents if agents is None else agents
        idx = [self._index[a] for a in agents]
        mat = self.encoding.encode([perceptions[i] for i in idx])
        if self.flat:
            return {a: mat[k] for k, a in enumerate(agents)}
        shapes, slices = self._shapes, self._slices
        return {
            a: {name: mat[k, slices[name]].reshape(shapes[name]) for name in shapes}
            for k, a in enumerate(agents)
        }

    def _actions(self, actions: Mapping[str, Any]) -> list[Action]:
        trial = self.trial
        assert trial is not None
        out: list[Action] = [STOP] * self.n_robots
        perceptions = self._perceptions
        for i in np.flatnonzero(~self._learner).tolist():  # scripted robots decide
            p = perceptions[i]
            out[i] = STOP if p is None else trial.controllers[i].act(p)
        if actions:
            names = [a for a in actions if a in self._index]
            unknown = [a for a in actions if a not in self._index]
            if unknown:
                raise ConfigError("actions", unknown[0], "agents among " + ", ".join(self.agents))
            mat = np.asarray([actions[a] for a in names], dtype=np.float64)
            if not np.isfinite(mat).all():
                bad = names[int(np.flatnonzero(~np.isfinite(mat).all(axis=1))[0])]
                raise ConfigError(f"actions[{bad}]", actions[bad], "finite numbers")
            index = self._index
            for a, act in zip(names, decode_many(self.form, mat), strict=True):
                out[index[a]] = act
        return out

    def _deliveries(
        self,
        acts: Sequence[Action],
        before: np.ndarray,
        after: np.ndarray,
        gone: np.ndarray,
        delivered0: dict[Kind, int],
    ) -> np.ndarray:
        """Each robot's reward from the items it delivered this step.

        A robot delivered what it carried before the step and not after, unless it was
        destroyed (its item went back to the lattice). One that gripped and delivered within
        the step (an item next to a sink) carried nothing before or after: the ledger's
        count tells how many such deliveries there were, and the grip asked for their kind.
        """
        assert self.trial is not None
        ledger = self.trial.backend.ledger
        dropped = (before != 0) & (after == 0) & ~gone
        kinds = np.where(dropped, before, 0)
        for k in (Kind.P, Kind.NP):
            missing = ledger.delivered[k] - delivered0[k] - int(np.count_nonzero(kinds == int(k)))
            if missing > 0:
                quick = [
                    i
                    for i, a in enumerate(acts)
                    if a.release and a.grip == k and before[i] == 0 and after[i] == 0
                ]
                for i in quick[:missing]:
                    kinds[i] = int(k)
        return np.where(kinds == _P, self.reward_P, 0.0) + np.where(
            kinds == _NP, self.reward_NP, 0.0
        )

    # --- rendering -----------------------------------------------------------------------

    def render(self) -> np.ndarray | None:
        """The current frame as an ``(h, w, 3)`` uint8 array (``render_mode="rgb_array"``)."""
        if self.render_mode is None or self.trial is None:
            return None
        from ..frames.observer import scene_of
        from ..frames.painter import ArenaPainter
        from ..frames.snapshot import Snapshot

        if self._painter is None:
            self._painter = ArenaPainter(scene_of(self.trial), width=self.render_width)
        return self._painter.paint(Snapshot.of(self.trial))

    def _close_painter(self) -> None:
        if self._painter is not None:
            self._painter.close()
            self._painter = None

    def close(self) -> None:
        """Free the painter."""
        self._close_painter()

    def state(self) -> np.ndarray:
        """The global state: every robot's true pose (x, y in cells, heading) and load."""
        if self.trial is None:
            raise RuntimeError("state() before reset()")
        b = self.trial.backend
        return np.column_stack([b.poses(), b.carried()]).astype(np.float32)
