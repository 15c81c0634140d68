"""The foraging controllers, one module each, registered by name on import."""

from . import naive  # noqa: F401
