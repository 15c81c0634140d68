"""The Rerun viewer, the optional ``viz`` extra: watch a run live or save it as a recording.

Nothing here imports rerun at import time: a :class:`RerunSession` does, and a missing install
is a one-line :class:`~epuck_swarm.errors.ConfigError` saying ``pip install
"epuck-swarm[viz]"``. A session makes one :class:`RerunObserver` (one recording) per run.
"""

from .observer import RerunObserver
from .session import MissingViz, RerunSession, Target, recording_id, recording_name, require_rerun

__all__ = [
    "MissingViz",
    "RerunObserver",
    "RerunSession",
    "Target",
    "recording_id",
    "recording_name",
    "require_rerun",
]
