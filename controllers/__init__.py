"""The foraging controllers, one module each, registered by name on import."""

from . import desert_ant, honey_bee, naive  # noqa: F401
