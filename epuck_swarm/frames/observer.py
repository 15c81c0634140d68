"""The frame observer: every K steps, paint the arena and hand the frame to PNG files or a movie.

``run --frames DIR`` writes ``DIR/step_<t>.png``; ``--movie FILE`` writes one movie. With
``--runs N > 1`` each run gets its own: ``DIR/seed<seed>/`` and ``FILE-seed<seed>.gif``, as
``--rerun save=`` names its recordings. Frames are taken at step 0, every ``every`` steps and
at the last step, so the first and last pictures of a run are always there.
"""

from __future__ import annotations

import math
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import ConfigError
from .movie import MovieWriter, check_movie_path, warn_gif_memory
from .painter import BASE_WIDTH, ArenaPainter, Scene, frame_shape
from .snapshot import Snapshot, state_order

if TYPE_CHECKING:
    from ..runspec import RunSpec
    from ..trial import Trial

#: Frame width limits (pixels): below, the legend does not fit; above, frames cost seconds.
MIN_WIDTH, MAX_WIDTH = 240, 2560
#: The frame files of a run, ``step_<t>.png`` with t zero-padded to this many digits at least.
FRAME_GLOB, MIN_DIGITS = "step_*.png", 5
#: zlib level of the PNG frames: 1 writes about 3x faster than the default 6 for files about
#: a fifth larger (flat colours compress well either way).
PNG_COMPRESS_LEVEL = 1


def _check_writable(directory: Path, flag: str, value: str) -> None:
    """Create ``directory`` if needed and prove a file can be written there."""
    try:
        directory.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=directory, prefix=".write-test-"):
            pass
    except OSError as e:
        raise ConfigError(flag, value, f"a writable location ({e.strerror or e})") from None


@dataclass(frozen=True)
class FrameOptions:
    """What pictures a ``run`` makes (the ``--frames`` and ``--movie`` flags).

    Attributes:
        frames: the folder of PNG frames, or None.
        every: a frame every ``every`` steps (plus step 0 and the last step).
        movie: a ``.gif`` or ``.mp4`` file, or None.
        fps: the movie's frames per second.
        width: frame width in pixels (rounded to a multiple of 16).
        detail: also draw the proximity rays and camera fields.
    """

    frames: Path | None = None
    every: int = 10
    movie: Path | None = None
    fps: float = 10.0
    width: int = BASE_WIDTH
    detail: bool = False

    @property
    def active(self) -> bool:
        """Whether any picture is asked for."""
        return self.frames is not None or self.movie is not None

    def check(self, spec: RunSpec) -> None:
        """Fail before any simulation on a bad value, a missing package or a locked folder.

        Also warns when a GIF's frames would fill memory (see :mod:`.movie`).
        """
        if isinstance(self.every, bool) or not isinstance(self.every, int) or self.every < 1:
            raise ConfigError("--frame-every", self.every, "an integer >= 1 (steps)")
        if not (isinstance(self.fps, int | float) and math.isfinite(self.fps) and self.fps > 0):
            raise ConfigError("--movie-fps", self.fps, "a number > 0 (frames per second)")
        if not isinstance(self.width, int) or not MIN_WIDTH <= self.width <= MAX_WIDTH:
            raise ConfigError(
                "--frame-width", self.width, f"an integer from {MIN_WIDTH} to {MAX_WIDTH} (pixels)"
            )
        if self.frames is not None:
            if self.frames.exists() and not self.frames.is_dir():
                raise ConfigError("--frames", str(self.frames), "a directory (this is a file)")
            _check_writable(self.frames, "--frames", str(self.frames))
        if self.movie is not None:
            check_movie_path(self.movie)
            if self.movie.is_dir():
                raise ConfigError("--movie", str(self.movie), "a file, not a directory")
            _check_writable(self.movie.parent, "--movie", str(self.movie))
            warn_gif_memory(self.movie, spec.steps // self.every + 2, frame_shape(self.width))

    def frame_dir(self, seed: int, runs: int) -> Path | None:
        """The PNG folder of one run: DIR itself for a single run, else DIR/seed<seed>."""
        if self.frames is None:
            return None
        return self.frames if runs == 1 else self.frames / f"seed{seed}"

    def movie_file(self, seed: int, runs: int) -> Path | None:
        """The movie of one run: FILE itself for a single run, else FILE-seed<seed>.ext."""
        if self.movie is None:
            return None
        if runs == 1:
            return self.movie
        return self.movie.with_name(f"{self.movie.stem}-seed{seed}{self.movie.suffix}")


class FrameObserver:
    """Paints one trial every ``options.every`` steps into PNG files and/or a movie.

    Args:
        options: the pictures asked for.
        runs: how many runs the command makes (decides the output names).
    """

    def __init__(self, options: FrameOptions, runs: int = 1):
        self.options, self.runs = options, runs
        self.painter: ArenaPainter | None = None
        self.movie: MovieWriter | None = None
        self.directory: Path | None = None
        self.written: list[Path] = []  # PNG frames, in order
        self.painted = 0  # frames drawn, for the PNG files and the movie alike
        self.render_seconds = 0.0  # painting, writing and encoding: the cost of the pictures
        self._digits = MIN_DIGITS
        self._last = -1

    # --- Observer protocol -------------------------------------------------------------

    def start(self, trial: Trial) -> None:
        """Build the painter and the outputs, then take the step-0 frame."""
        t0 = time.perf_counter()
        o = self.options
        self._digits = max(MIN_DIGITS, len(str(trial.plan.steps)))
        self.painter = ArenaPainter(scene_of(trial), width=o.width, detail=o.detail)
        self.directory = o.frame_dir(trial.seed, self.runs)
        if self.directory is not None:
            self.directory.mkdir(parents=True, exist_ok=True)
            for old in self.directory.glob(FRAME_GLOB):  # a previous run's frames
                old.unlink()
        movie = o.movie_file(trial.seed, self.runs)
        if movie is not None:
            self.movie = MovieWriter(movie, o.fps, palette=self.painter.palette())
        self.render_seconds += time.perf_counter() - t0
        self._take(trial)

    def after_step(self, trial: Trial) -> None:
        """Take a frame on the period."""
        if trial.t % self.options.every == 0:
            self._take(trial)

    def finish(self, trial: Trial) -> None:
        """Take the last step's frame if it was off the period, and finish the movie."""
        if self._last != trial.t:
            self._take(trial)
        t0 = time.perf_counter()
        if self.movie is not None:
            self.movie.close()
        self.render_seconds += time.perf_counter() - t0
        if self.painter is not None:
            self.painter.close()

    # --- frames --------------------------------------------------------------------------

    def _take(self, trial: Trial) -> None:
        assert self.painter is not None  # made by start()
        t0 = time.perf_counter()
        frame = self.painter.paint(Snapshot.of(trial))
        if self.directory is not None:
            from PIL import Image

            path = self.directory / f"step_{trial.t:0{self._digits}d}.png"
            Image.fromarray(frame).save(path, compress_level=PNG_COMPRESS_LEVEL)
            self.written.append(path)
        if self.movie is not None:
            self.movie.append(frame)
        self.painted += 1
        self._last = trial.t
        self.render_seconds += time.perf_counter() - t0


def scene_of(trial: Trial) -> Scene:
    """What stays the same in every frame of ``trial`` (its arena, sinks, states, sensors)."""
    from ..viz.session import recording_name

    sensors = trial.plan.engine.sensors
    continuous = trial.plan.backend != "grid"
    return Scene(
        size=trial.world.size,
        sinks=tuple(trial.world.sinks),
        name=recording_name(trial),
        states=tuple(state_order(trial.controllers, trial.plan.faults.active)),
        step_seconds=trial.backend.step_seconds if continuous else None,
        proximity_range=sensors.proximity_range,
        camera_range=sensors.camera_range,
        camera_fov=sensors.camera_fov,
        proximity_bearings=sensors.bearings,
    )
