"""``python -m epuck_swarm`` is the ``epuck-swarm`` command."""

import sys

from .cli import main

sys.exit(main())
