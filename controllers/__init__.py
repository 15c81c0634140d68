"""The foraging controllers, one module each, listed by name in ``epuck_swarm.catalogue``.

Importing this package imports none of them: the registry imports a controller's module
the first time its name is asked for (``epuck_swarm.registry.get``).
"""
