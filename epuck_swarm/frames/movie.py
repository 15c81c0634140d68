"""Movies of a run: GIF with Pillow alone, MP4 through imageio and its ffmpeg plugin.

A GIF needs no extra package: Pillow comes with matplotlib. Each frame is mapped onto one
fixed palette and handed to Pillow as a palette image; imageio's GIF writer takes only arrays
and leaves the palette to Pillow's per-frame normalisation, about 100 ms a frame where this
costs about 10 ms. An MP4 goes through imageio and imageio-ffmpeg (the ``movie`` extra, whose
wheel ships an ffmpeg binary), imported only when an MP4 is asked for.

The checks run before the trial starts, so a missing package or a wrong file name costs no
simulation time: each is a one-line :class:`~epuck_swarm.errors.ConfigError` saying what to
install or what is allowed.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ..errors import ConfigError

FLAG = "--movie"
#: The movie formats, by file suffix.
SUFFIXES = (".gif", ".mp4")
ALLOWED = "FILE.gif or FILE.mp4"
INSTALL_HINT = 'pip install "epuck-swarm[movie]"'
#: A GIF keeps every frame in memory until it is written (Pillow writes all frames at once);
#: past this many bytes of frames, say so before the run starts.
GIF_MEMORY_WARNING = 1 << 30
#: MP4 encoding: quality 7 of 10 keeps a frame's flat colours sharp at a few kB per frame.
MP4_QUALITY = 7


class MissingMovie(ConfigError):
    """imageio or its ffmpeg plugin, needed for an MP4, is not installed: say how to get it."""

    def __init__(self, message: str, value: str):
        super().__init__(FLAG, value, INSTALL_HINT)
        self.args = (message,)


def check_movie_path(path: Path) -> str:
    """The format (``gif`` or ``mp4``) of a movie file, after checking what it needs.

    Args:
        path: the ``--movie`` value.

    Raises:
        ConfigError: a suffix other than .gif or .mp4.
        MissingMovie: an MP4 without imageio or imageio-ffmpeg.
    """
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES or not path.stem:
        raise ConfigError(FLAG, str(path), ALLOWED)
    if suffix == ".mp4":
        _require_ffmpeg(path)
    return suffix[1:]


def _require_ffmpeg(path: Path):
    """``imageio.v2`` with a working ffmpeg, or a :class:`MissingMovie` error."""
    try:
        import imageio.v2 as iio
    except ImportError:
        raise MissingMovie(
            f"{FLAG} {path}: an MP4 needs imageio and imageio-ffmpeg: "
            f"{INSTALL_HINT}; FILE.gif needs nothing more",
            str(path),
        ) from None
    try:
        import imageio_ffmpeg

        imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError):
        raise MissingMovie(
            f"{FLAG} {path}: an MP4 needs the ffmpeg plugin: pip install "
            f"imageio-ffmpeg (or {INSTALL_HINT}); FILE.gif needs nothing more",
            str(path),
        ) from None
    return iio


def warn_gif_memory(path: Path, frames: int, shape: tuple[int, int]) -> None:
    """One line on stderr when a GIF's frames would take a lot of memory."""
    need = frames * shape[0] * shape[1]  # one palette byte per pixel
    if path.suffix.lower() == ".gif" and need > GIF_MEMORY_WARNING:
        print(
            f"epuck-swarm: warning: {FLAG} {path}: {frames} GIF frames hold about "
            f"{need / 2**30:.1f} GiB until the end of the run; a larger --frame-every or "
            "an .mp4 file needs less",
            file=sys.stderr,
        )


def grey_ramp() -> np.ndarray:
    """A palette of 256 greys, for GIF frames that bring none."""
    return np.repeat(np.arange(256, dtype=np.uint8)[:, None], 3, axis=1)


class MovieWriter:
    """Appends frames to one movie file; the file is complete after :meth:`close`.

    Args:
        path: a ``.gif`` or ``.mp4`` file (checked with :func:`check_movie_path`).
        fps: frames per second of playback.
        palette: ``(k, 3)`` uint8, k <= 256: the colours of a GIF's frames (see
            :meth:`~.painter.ArenaPainter.palette`); each pixel takes the nearest one.
    """

    def __init__(self, path: Path, fps: float, palette: np.ndarray | None = None):
        self.path, self.fps = path, fps
        self.kind = check_movie_path(path)
        self.frames = 0
        path.parent.mkdir(parents=True, exist_ok=True)
        if self.kind == "gif":
            from PIL import Image

            colors = np.asarray(palette if palette is not None else grey_ramp(), np.uint8)
            # Padding repeats the last colour, so it never wins a nearest match.
            full = np.concatenate([colors, np.repeat(colors[-1:], 256 - len(colors), axis=0)])
            self._lookup = Image.new("P", (1, 1))
            self._lookup.putpalette(full.tobytes())
            self._gif: list = []
        else:
            iio = _require_ffmpeg(path)
            # macro_block_size 16 matches the frame sides (painter.SIDE_MULTIPLE).
            self._mp4 = iio.get_writer(
                path,
                format="FFMPEG",
                mode="I",
                fps=fps,
                codec="libx264",
                quality=MP4_QUALITY,
                pixelformat="yuv420p",
                macro_block_size=16,
                ffmpeg_log_level="error",
            )

    def append(self, frame: np.ndarray) -> None:
        """Add one ``(height, width, 3)`` uint8 frame."""
        if self.kind == "gif":
            from PIL import Image

            # Mapped now onto the one palette: one byte per pixel in memory until the end,
            # and the same colour for the same thing in every frame.
            self._gif.append(
                Image.fromarray(frame).quantize(palette=self._lookup, dither=Image.Dither.NONE)
            )
        else:
            self._mp4.append_data(frame)
        self.frames += 1

    def close(self) -> Path:
        """Finish the file and return its path."""
        if self.kind == "mp4":
            self._mp4.close()
        elif self._gif:
            first, *rest = self._gif
            first.save(
                self.path, save_all=True, append_images=rest, duration=1000.0 / self.fps, loop=0
            )
            self._gif = []
        return self.path
