"""The one list of built-in controllers and world generators: name -> the module defining it.

The engine imports none of these at module import: :mod:`epuck_swarm.registry` and
:func:`epuck_swarm.worlds.generate` import a module the first time its name is asked for, so that a
controller module can import the registry (to build its ``ControllerSpec``) without a cycle.
Adding an algorithm is one file in ``controllers/`` and one line here (``docs/controllers.md``);
``tests/test_registration.py`` fails if a module in ``controllers/`` or ``worlds/`` is missing.
"""

from __future__ import annotations

#: Controller name -> module whose ``SPEC`` is its :class:`~epuck_swarm.registry.ControllerSpec`.
CONTROLLERS: dict[str, str] = {
    "naive": "epuck_swarm.controllers.naive",
    "desert_ant": "epuck_swarm.controllers.desert_ant",
    "honey_bee": "epuck_swarm.controllers.honey_bee",
    "braitenberg": "epuck_swarm.controllers.braitenberg",
    "evolved": "epuck_swarm.controllers.evolved",
    "threshold": "epuck_swarm.controllers.threshold",
    "threshold_learning": "epuck_swarm.controllers.threshold_learning",
    "webots": "epuck_swarm.controllers.webots",
}

#: Item distribution name -> module that registers its generator
#: (``@epuck_swarm.worlds.register(name)``).
GENERATORS: dict[str, str] = {
    "uniform": "epuck_swarm.worlds.uniform",
    "gaussian": "epuck_swarm.worlds.gaussian",
    "vein": "epuck_swarm.worlds.vein",
    "clustered": "epuck_swarm.worlds.clustered",
}
