"""epuck-swarm: prioritized foraging by e-puck swarms, in continuous physics and on the grid."""

__version__ = "0.1.0"

# Where numba caches the engine's kernels, decided before numba is imported (compiled.py).
from . import compiled as _compiled  # noqa: E402,F401
