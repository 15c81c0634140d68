"""``foraging_v0``: the foraging task, built as PettingZoo's own environments are.

>>> from epuck_swarm.envs import foraging_v0
>>> env = foraging_v0.parallel_env(size=12, density=0.2, steps=20)  # doctest: +SKIP

``parallel_env(**config)`` is the :class:`~epuck_swarm.envs.foraging.ForagingEnv` (its
docstring is this environment's documentation); ``env(**config)`` the same as an AEC
environment (PettingZoo's ``parallel_to_aec``); ``raw_env`` the class.
"""

from __future__ import annotations

from typing import Any

from .foraging import ForagingEnv

raw_env = ForagingEnv


def parallel_env(**config: Any) -> ForagingEnv:
    """The foraging task as a ``ParallelEnv`` (keywords: :class:`ForagingEnv`'s)."""
    return ForagingEnv(**config)


def env(**config: Any):
    """The foraging task as an AEC environment, one robot acting at a time."""
    from pettingzoo.utils.conversions import parallel_to_aec

    return parallel_to_aec(ForagingEnv(**config))
