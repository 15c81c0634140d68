"""epuck-swarm: prioritized foraging by e-puck swarms, in continuous physics and on the grid."""

__version__ = "0.1.0"
