"""Pictures of a run: matplotlib frames of the arena, written as PNG files or a movie.

The Rerun viewer needs a GPU or a browser; these pictures need neither, so a trial can be
shown in a paper, a slide or an issue from a machine with no display. They draw what the
viewer draws (:mod:`epuck_swarm.viz.scene`: sinks, items by kind, robots by state with their
heading, carried items; optionally proximity rays and camera fields), with the step, tau,
E_P and E_NP in the title.

- :mod:`.snapshot`: what one frame shows, copied from a trial (numpy only).
- :mod:`.painter`: the matplotlib figure, built once and updated per frame.
- :mod:`.movie`: GIF files with Pillow, MP4 files through imageio (the ``movie`` extra).
- :mod:`.observer`: the trial observer that ties them together, and the output names.

Rendering only reads the trial, so a run gives the same result with or without pictures.
"""

from .observer import FrameObserver, FrameOptions

__all__ = ["FrameObserver", "FrameOptions"]
