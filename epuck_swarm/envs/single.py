"""Gymnasium single-agent views of the foraging task, for single-agent learners.

- :class:`OneLearner`: one robot is the agent; every other robot is driven by the run's
  ``algorithm`` (naive by default), as in a run. Observation, action and reward are that
  robot's (``ForagingEnv(learners=[i])``).
- :class:`SharedPolicy`: one policy drives the whole swarm: the observation is every
  robot's flat observation stacked, ``(n, obs)``, the action every robot's action stacked,
  ``(n, act)``, the reward the team's. A destroyed robot's row reads zero and its action is
  ignored.

Both are registered with Gymnasium as ``epuck_swarm/OneLearner-v0`` and
``epuck_swarm/SharedPolicy-v0`` (``gymnasium.make``) when :mod:`epuck_swarm.envs` is imported.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .foraging import ForagingEnv


class OneLearner(gym.Env):
    """One robot learns among scripted ones (keywords: :class:`ForagingEnv`'s).

    Args:
        learner: the learning robot's index.
        render_mode: None or ``"rgb_array"``.
        config: the environment's keywords; ``algorithm`` drives the other robots.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, learner: int = 0, render_mode: str | None = None, **config: Any):
        self.env = ForagingEnv(learners=[learner], render_mode=render_mode, **config)
        self.agent = self.env.possible_agents[0]
        self.render_mode = render_mode
        self.observation_space = self.env.observation_space(self.agent)
        self.action_space = self.env.action_space(self.agent)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start the run of ``seed`` (``ForagingEnv.reset``)."""
        super().reset(seed=seed)
        obs, infos = self.env.reset(seed=seed, options=options)
        self._last = obs[self.agent]
        return self._last, infos[self.agent]

    def step(self, action):
        """One step: the learner's action, the scripted robots' own decisions."""
        obs, rewards, terms, truncs, infos = self.env.step({self.agent: action})
        a = self.agent
        if a in obs:
            self._last = obs[a]
        return self._last, rewards[a], terms[a], truncs[a], infos[a]

    def render(self):
        """The current frame (``render_mode="rgb_array"``)."""
        return self.env.render()

    def close(self):
        """Free the painter."""
        self.env.close()


class SharedPolicy(gym.Env):
    """One policy over the swarm's stacked observations (keywords: :class:`ForagingEnv`'s).

    Args:
        render_mode: None or ``"rgb_array"``.
        config: the environment's keywords (``flat`` is always on).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, render_mode: str | None = None, **config: Any):
        config.pop("flat", None)
        config.setdefault("shared_reward", True)
        self.env = ForagingEnv(flat=True, render_mode=render_mode, **config)
        self.render_mode = render_mode
        n = len(self.env.possible_agents)
        one_obs = self.env.observation_space(self.env.possible_agents[0])
        one_act = self.env.action_space(self.env.possible_agents[0])
        assert isinstance(one_obs, spaces.Box) and isinstance(one_act, spaces.Box)
        self.observation_space = spaces.Box(
            np.tile(one_obs.low, (n, 1)), np.tile(one_obs.high, (n, 1)), dtype=np.float32
        )
        self.action_space = spaces.Box(
            np.tile(one_act.low, (n, 1)), np.tile(one_act.high, (n, 1)), dtype=np.float32
        )
        self._rows = {a: k for k, a in enumerate(self.env.possible_agents)}
        self._shape = (n, one_obs.shape[0])
        self._obs = np.zeros(self._shape, dtype=np.float32)

    def _stack(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        out = np.zeros(self._shape, dtype=np.float32)
        for a, o in obs.items():
            out[self._rows[a]] = o
        return out

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start the run of ``seed`` (``ForagingEnv.reset``)."""
        super().reset(seed=seed)
        obs, _ = self.env.reset(seed=seed, options=options)
        self._obs = self._stack(obs)
        return self._obs, {}

    def step(self, action):
        """One step of the whole swarm; the reward is the team's."""
        action = np.asarray(action)
        acts = {a: action[self._rows[a]] for a in self.env.agents}
        live = list(self.env.agents)
        obs, rewards, terms, truncs, infos = self.env.step(acts)
        if obs:
            self._obs = self._stack(obs)
        reward = float(next(iter(rewards.values()))) if rewards else 0.0
        if not self.env.shared_reward:
            reward = float(sum(rewards.values()))
        truncated = any(truncs.values())
        terminated = not truncated and not self.env.agents
        info = infos[live[0]] if live and live[0] in infos else {}
        return self._obs, reward, terminated, truncated, info

    def render(self):
        """The current frame (``render_mode="rgb_array"``)."""
        return self.env.render()

    def close(self):
        """Free the painter."""
        self.env.close()
