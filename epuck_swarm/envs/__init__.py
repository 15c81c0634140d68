"""Learning environments on top of a trial: PettingZoo's ``ParallelEnv`` and Gymnasium.

- :mod:`.foraging_v0`: the foraging task, every robot an agent (``parallel_env``, ``env``).
- :mod:`.single`: Gymnasium single-agent views of it: one learner among scripted robots
  (:class:`~.single.OneLearner`), or one policy over the swarm's stacked observations
  (:class:`~.single.SharedPolicy`).

They need the ``learn`` extra (``pip install 'epuck-swarm[learn]'``); docs/learning.md
shows them in use. Observations come from :mod:`epuck_swarm.observation`, the mapping the
evolved controller uses too.
"""

from __future__ import annotations

try:
    import gymnasium as _gymnasium  # noqa: F401
    import pettingzoo as _pettingzoo  # noqa: F401
except ImportError as e:  # pragma: no cover - the extra is missing
    raise ImportError(
        f"epuck_swarm.envs needs the learn extra ({e.name} is missing): "
        "pip install 'epuck-swarm[learn]'"
    ) from e

from gymnasium.envs.registration import register as _register
from gymnasium.envs.registration import registry as _registry

from . import foraging_v0

#: Gymnasium ids of the single-agent views (:mod:`.single`).
GYM_IDS = {
    "epuck_swarm/OneLearner-v0": "epuck_swarm.envs.single:OneLearner",
    "epuck_swarm/SharedPolicy-v0": "epuck_swarm.envs.single:SharedPolicy",
}
for _id, _entry in GYM_IDS.items():
    if _id not in _registry:
        _register(id=_id, entry_point=_entry)

__all__ = ["GYM_IDS", "foraging_v0"]
