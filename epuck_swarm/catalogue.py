"""The one list of built-in controllers and world generators: name -> the module defining it.

The engine imports none of these at module import: :mod:`epuck_swarm.registry` and
:func:`worlds.generate` import a module the first time its name is asked for, so that a
controller module can import the registry (to build its ``ControllerSpec``) without a cycle.
Adding an algorithm is one file in ``controllers/`` and one line here (``docs/controllers.md``);
``tests/test_registration.py`` fails if a module in ``controllers/`` or ``worlds/`` is missing.
"""

from __future__ import annotations

#: Controller name -> module whose ``SPEC`` is its :class:`~epuck_swarm.registry.ControllerSpec`.
CONTROLLERS: dict[str, str] = {
    "naive": "controllers.naive",
    "desert_ant": "controllers.desert_ant",
    "honey_bee": "controllers.honey_bee",
    "braitenberg": "controllers.braitenberg",
    "threshold": "controllers.threshold",
    "threshold_learning": "controllers.threshold_learning",
}

#: Item distribution name -> module that registers its generator (``@worlds.register(name)``).
GENERATORS: dict[str, str] = {
    "uniform": "worlds.uniform",
    "gaussian": "worlds.gaussian",
    "vein": "worlds.vein",
    "clustered": "worlds.clustered",
}
