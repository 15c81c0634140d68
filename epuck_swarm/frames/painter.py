"""The arena as a matplotlib figure, built once per run and updated for every frame.

Rebuilding a figure per frame costs several times more than moving its artists, so the
painter makes the static parts (arena outline, sinks, legend) once and then only replaces the
item image, the robot discs, headings, carried items and the title. It uses matplotlib's
object API on an Agg canvas: no pyplot, no global state, no display.

Sizes and colours are the Rerun viewer's (:mod:`epuck_swarm.viz.scene`), lengths in cells.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, cast

import numpy as np

from ..contract import PROXIMITY_BEARINGS, Kind
from ..recorder import DESTROYED
from ..viz.scene import (
    ARENA_COLOR,
    CAMERA_COLOR,
    CARRIED_RADIUS,
    CIRCLE_SEGMENTS,
    FULL_CIRCLE,
    HEADING_LENGTH,
    KIND_COLORS,
    LED_COLORS,
    LED_RADIUS,
    PALETTE,
    RAY_COLOR,
    ROBOT_RADIUS,
)
from ..world import Sink
from .snapshot import Snapshot

if TYPE_CHECKING:
    from matplotlib.artist import Artist

#: A frame's height over its width: the square arena, two title lines and the legend.
ASPECT = 1.2
#: Frame sides are rounded to a multiple of this (video encoders want multiples of 16).
SIDE_MULTIPLE = 16
#: The share of its cell's side an item is drawn over, centred: half a cell, the side of the
#: continuous backend's item body (``physics.item_size``), so neighbours stay apart.
ITEM_SIDE = 0.5
#: Below this many frame pixels per cell the gap around an item is invisible: items then
#: fill their cell, so that none falls between pixel centres.
MIN_INSET_PIXELS = 6
#: The frame width the font sizes are designed for (pixels).
BASE_WIDTH = 640
#: Robot colours by state: the viewer's palette without its blue and red, which here would
#: read as NP and P items (``KIND_COLORS``). Eight colours, as many as the honey bee's states.
STATE_PALETTE = tuple(c for i, c in enumerate(PALETTE) if i not in (0, 3))
#: Colour of destroyed robots (fault injection), apart from the state palette.
DESTROYED_COLOR = (70, 70, 70)
#: Lines: robot outlines and heading ticks.
OUTLINE_COLOR = (20, 20, 20)


def _rgb(c: Sequence[int]) -> tuple[float, float, float]:
    return cast("tuple[float, float, float]", tuple(v / 255.0 for v in c))  # c is RGB


def _segments(lines: np.ndarray) -> Sequence[np.ndarray]:
    """``(n, 2, 2)`` line ends as ``LineCollection.set_segments`` takes them (the array itself)."""
    return cast("Sequence[np.ndarray]", lines)


def frame_shape(width: int) -> tuple[int, int]:
    """``(height, width)`` in pixels of a frame about ``width`` pixels wide."""
    w = max(SIDE_MULTIPLE, int(round(width / SIDE_MULTIPLE)) * SIDE_MULTIPLE)
    h = int(math.ceil(w * ASPECT / SIDE_MULTIPLE)) * SIDE_MULTIPLE
    return h, w


class _PixelLayer:
    """An RGBA array put on the canvas pixel for pixel (no resampling, unlike ``imshow``).

    Attributes:
        image: ``(rows, cols, 4)`` uint8, bottom row first, or None to draw nothing.
        origin: the canvas pixel of the image's lower-left corner.
    """

    def __init__(self):
        self.image: np.ndarray | None = None
        self.origin = (0.0, 0.0)

    def set_animated(self, value: bool) -> None:
        """Always drawn by hand (blitting); kept for the artists' interface."""

    def draw(self, renderer) -> None:
        """Put the image on the canvas (``Figure.draw_artist`` calls this)."""
        if self.image is None:
            return
        gc = renderer.new_gc()
        renderer.draw_image(gc, *self.origin, self.image)
        gc.restore()


@dataclass(frozen=True)
class Scene:
    """What stays the same for a whole run.

    Attributes:
        size: Lambda (cells).
        sinks: the world's sinks.
        name: the run's description (configuration and seed), the title's first line.
        states: state names in colour order (:func:`~.snapshot.state_order`).
        step_seconds: seconds per step on the continuous backend, None on the grid.
        proximity_range: distance-sensor range from the body surface (cells).
        camera_range: camera range, centre to centre (cells).
        camera_fov: camera field of view (rad).
        proximity_bearings: the distance sensors' bearings (rad from the heading).
    """

    size: int
    sinks: tuple[Sink, ...]
    name: str
    states: tuple[str, ...]
    step_seconds: float | None
    proximity_range: float
    camera_range: float
    camera_fov: float
    proximity_bearings: tuple[float, ...] = PROXIMITY_BEARINGS


def _fmt(x: float) -> str:
    return "n/a" if math.isnan(x) else f"{x:.2f}"


class ArenaPainter:
    """Draws snapshots of one run as RGB frames of a fixed size.

    Args:
        scene: what stays the same for the run.
        width: frame width in pixels (rounded to a multiple of 16; the height follows).
        detail: also draw the proximity rays (full range) and the camera fields.
    """

    def __init__(self, scene: Scene, width: int = BASE_WIDTH, detail: bool = False):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.collections import EllipseCollection, LineCollection
        from matplotlib.figure import Figure

        self.scene, self.detail = scene, detail
        self.shape = frame_shape(width)
        h, w = self.shape
        dpi = 100.0
        self.fig = Figure(figsize=(w / dpi, h / dpi), dpi=dpi)
        self.canvas = FigureCanvasAgg(self.fig)
        scale = w / BASE_WIDTH
        side = 0.96 * w / h  # the axes' height as a fraction of the figure's
        legend_band = 1.0 - side - 0.085
        self.ax = ax = self.fig.add_axes((0.02, legend_band, 0.96, side))
        n = scene.size
        ax.set_xlim(0, n)
        ax.set_ylim(0, n)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        for spine in ax.spines.values():
            spine.set_color(_rgb(ARENA_COLOR))
            spine.set_linewidth(1.5 * scale)
        self._static(scale)
        self._legend(scale, legend_band)
        self._colors = np.array(
            [_rgb(STATE_PALETTE[i % len(STATE_PALETTE)]) + (1.0,) for i in range(len(scene.states))]
            or [(0.5, 0.5, 0.5, 1.0)]
        )
        if DESTROYED in scene.states:
            self._colors[scene.states.index(DESTROYED)] = _rgb(DESTROYED_COLOR) + (1.0,)
        self._index = {s: i for i, s in enumerate(scene.states)}
        self._kinds = np.zeros((max(int(k) for k in Kind) + 1, 4))
        for k, c in KIND_COLORS.items():
            self._kinds[int(k)] = _rgb(c) + (1.0,)
        self._lut = np.round(self._kinds * 255).astype(np.uint8)  # Kind value -> RGBA
        self._items = _PixelLayer()
        lw = 0.6 * scale
        self._rays = LineCollection(
            [],
            colors=[_rgb(RAY_COLOR[:3]) + (RAY_COLOR[3] / 255,)],
            linewidths=0.5 * scale,
            zorder=2,
        )
        self._camera = LineCollection(
            [],
            colors=[_rgb(CAMERA_COLOR[:3]) + (CAMERA_COLOR[3] / 255,)],
            linewidths=0.7 * scale,
            zorder=2,
        )
        ax.add_collection(self._rays)
        ax.add_collection(self._camera)
        self._robots = EllipseCollection(
            2 * ROBOT_RADIUS,
            2 * ROBOT_RADIUS,
            0,
            units="xy",
            offsets=np.zeros((0, 2)),
            offset_transform=ax.transData,
            edgecolors=[_rgb(OUTLINE_COLOR)],
            linewidths=lw,
            zorder=3,
        )
        self._headings = LineCollection(
            [], colors=[_rgb(OUTLINE_COLOR)], linewidths=1.2 * scale, zorder=4
        )
        self._carried = EllipseCollection(
            2 * CARRIED_RADIUS,
            2 * CARRIED_RADIUS,
            0,
            units="xy",
            offsets=np.zeros((0, 2)),
            offset_transform=ax.transData,
            edgecolors=["white"],
            linewidths=lw,
            zorder=5,
        )
        self._leds = EllipseCollection(
            2 * LED_RADIUS,
            2 * LED_RADIUS,
            0,
            units="xy",
            offsets=np.zeros((0, 2)),
            offset_transform=ax.transData,
            linewidths=0,
            zorder=6,
        )
        for artist in (self._robots, self._headings, self._carried, self._leds):
            ax.add_collection(artist)
        self._head = self.fig.text(
            0.5, 1 - 0.012, scene.name, ha="center", va="top", fontsize=7.5 * scale, color="0.3"
        )
        self._title = self.fig.text(0.5, 1 - 0.045, "", ha="center", va="top", fontsize=11 * scale)
        # Blitting: the static parts (legend, sinks, outline, first title line) are drawn
        # once; each frame restores them and draws only what moves, about 5x cheaper.
        # The item layer is drawn as an Artist is (``draw``, ``set_animated``) without being one.
        self._moving: tuple[Artist, ...] = (
            cast("Artist", self._items),
            self._rays,
            self._camera,
            self._robots,
            self._headings,
            self._carried,
            self._leds,
            self._title,
        )
        for moving in self._moving:
            moving.set_animated(True)
        self.canvas.draw()
        self._background = self.canvas.copy_from_bbox(self.fig.bbox)
        self._cells = self._pixel_cells()

    # --- built once ----------------------------------------------------------------------

    def _static(self, scale: float) -> None:
        from matplotlib.patches import Rectangle

        for s in self.scene.sinks:
            color = _rgb(KIND_COLORS[s.kind])
            self.ax.add_patch(
                Rectangle(
                    (s.x0, s.y0),
                    s.x1 - s.x0,
                    s.y1 - s.y0,
                    facecolor=color + (0.25,),
                    edgecolor=color,
                    linewidth=1.5 * scale,
                    zorder=0,
                )
            )

    def _legend(self, scale: float, band: float) -> None:
        from matplotlib.lines import Line2D

        def disc(color, label, size=7):
            return Line2D(
                [],
                [],
                linestyle="none",
                marker="o",
                markersize=size * scale,
                markerfacecolor=_rgb(color),
                markeredgecolor=_rgb(OUTLINE_COLOR),
                markeredgewidth=0.5 * scale,
                label=label,
            )

        def square(color, label):
            return Line2D(
                [],
                [],
                linestyle="none",
                marker="s",
                markersize=5 * scale,
                markerfacecolor=_rgb(color),
                markeredgecolor="none",
                label=label,
            )

        states = self.scene.states
        handles = [
            disc(DESTROYED_COLOR if s == DESTROYED else STATE_PALETTE[i % len(STATE_PALETTE)], s)
            for i, s in enumerate(states)
        ]
        handles += [square(KIND_COLORS[Kind.P], "P item"), square(KIND_COLORS[Kind.NP], "NP item")]
        ncol = min(len(handles), 5)
        self.fig.legend(
            handles=handles,
            loc="center",
            bbox_to_anchor=(0.5, band / 2),
            ncol=ncol,
            frameon=False,
            fontsize=7.5 * scale,
            handletextpad=0.3,
            columnspacing=1.0,
            borderaxespad=0.0,
        )

    # --- per frame -----------------------------------------------------------------------

    def paint(self, snap: Snapshot) -> np.ndarray:
        """The frame of ``snap`` as an ``(height, width, 3)`` uint8 array."""
        self._items.image = self._item_image(snap.lattice)
        xy, th = snap.xy, snap.heading
        unit = np.column_stack([np.cos(th), np.sin(th)])
        fallback = len(self._colors) - 1
        ids = np.fromiter(
            (self._index.get(s, fallback) for s in snap.states),
            dtype=np.int64,
            count=len(snap.states),
        )
        self._robots.set_offsets(xy)
        # matplotlib's stub takes no (n, 4) RGBA array, which set_facecolor does take
        self._robots.set_facecolor(self._colors[ids])  # type: ignore[arg-type]
        self._headings.set_segments(_segments(np.stack([xy, xy + HEADING_LENGTH * unit], axis=1)))
        held = snap.carried != Kind.NOTHING
        self._carried.set_offsets((xy + ROBOT_RADIUS * unit)[held].reshape(-1, 2))
        self._carried.set_facecolor(self._kinds[snap.carried[held].astype(np.int64)])
        self._leds.set_offsets(snap.leds)
        self._leds.set_facecolor(snap.led_colors / 255.0)  # type: ignore[arg-type]
        if self.detail:
            self._rays.set_segments(_segments(self._ray_segments(xy, th)))
            self._camera.set_segments(_segments(self._camera_fields(xy, th)))
        self._title.set_text(self.caption(snap))
        self.canvas.restore_region(self._background)
        for artist in self._moving:
            self.fig.draw_artist(artist)
        return np.asarray(self.canvas.buffer_rgba())[:, :, :3].copy()

    def palette(self) -> np.ndarray:
        """The colours a frame is made of, at most 256: ``(k, 3)`` uint8 RGB.

        A GIF frame holds 256 colours. Mapping every frame onto this one palette (the scene's
        colours, their antialiasing blends with the white ground and the dark outlines, and a
        grey ramp for text) keeps each colour exact from frame to frame and costs a few
        milliseconds, where an adaptive palette per frame costs a hundred or more.
        """
        white, dark = np.array([255.0] * 3), np.array(OUTLINE_COLOR, dtype=float)
        bases = [
            (255, 255, 255),
            OUTLINE_COLOR,
            ARENA_COLOR,
            DESTROYED_COLOR,
            *KIND_COLORS.values(),
            *STATE_PALETTE[: max(1, len(self.scene.states))],
            *dict.fromkeys(LED_COLORS),
        ]
        for c, alpha in (
            (RAY_COLOR[:3], RAY_COLOR[3] / 255),
            (CAMERA_COLOR[:3], CAMERA_COLOR[3] / 255),
        ):
            bases.append(tuple(np.array(c) * alpha + white * (1 - alpha)))
        for c in KIND_COLORS.values():  # the sinks' fill
            bases.append(tuple(np.array(c) * 0.25 + white * 0.75))
        colors = [np.array(c, dtype=float) for c in bases]
        for base in list(colors):
            for a in (0.2, 0.4, 0.6, 0.8):
                colors += [base * (1 - a) + white * a, base * (1 - a) + dark * a]
        colors += [np.array([g] * 3) for g in np.linspace(0, 255, 24)]
        table = np.unique(np.round(np.array(colors)).astype(np.uint8), axis=0)
        return table[:256]

    def close(self) -> None:
        """Free the figure (a painter is not used after this)."""
        self.fig.clear()

    def _pixel_cells(self) -> tuple[np.ndarray, np.ndarray]:
        """The cell under each pixel of the arena: x per column, y per row (-1: no item there).

        Items are drawn straight onto the canvas at its own resolution, which costs a
        fraction of an image artist's resampling.
        """
        n = self.scene.size
        (x0, y0), (x1, y1) = self.ax.transData.transform([(0.0, 0.0), (float(n), float(n))])
        cols = np.arange(math.ceil(x0), math.floor(x1))
        rows = np.arange(math.ceil(y0), math.floor(y1))  # bottom row first, as Agg takes it
        self._items.origin = (float(cols[0]), float(rows[0]))
        inset = (x1 - x0) / n >= MIN_INSET_PIXELS
        lo, hi = (1 - ITEM_SIDE) / 2, (1 + ITEM_SIDE) / 2

        def cells(pixels: np.ndarray, start: float, end: float) -> np.ndarray:
            at = (pixels + 0.5 - start) / (end - start) * n
            idx = np.clip(np.floor(at).astype(np.int64), 0, n - 1)
            if inset:
                frac = at - np.floor(at)
                idx[(frac < lo) | (frac >= hi)] = -1
            return idx

        return cells(cols, x0, x1), cells(rows, y0, y1)

    def _item_image(self, lattice: np.ndarray) -> np.ndarray:
        """``(rows, cols, 4)`` RGBA of the items over the arena's pixels (transparent: none)."""
        cx, cy = self._cells
        kinds = np.asarray(lattice)[np.maximum(cx, 0)[None, :], np.maximum(cy, 0)[:, None]]
        kinds = np.where((cx[None, :] < 0) | (cy[:, None] < 0), int(Kind.NOTHING), kinds)
        return self._lut[kinds]

    def caption(self, snap: Snapshot) -> str:
        """The title line of a frame: the step (and simulated time), tau, E_P and E_NP."""
        when = f"step {snap.t:,} of {snap.steps:,}"
        if self.scene.step_seconds is not None:
            when += f" ({snap.t * self.scene.step_seconds:,.0f} s)"
        return (
            f"{when}    τ = {_fmt(snap.tau)}    E_P = {_fmt(snap.E_P)}    E_NP = {_fmt(snap.E_NP)}"
        )

    def _ray_segments(self, xy: np.ndarray, th: np.ndarray) -> np.ndarray:
        """The 8 proximity rays of every robot, body surface to full range: ``(8n, 2, 2)``."""
        ang = th[:, None] + np.asarray(self.scene.proximity_bearings)[None, :]
        unit = np.stack([np.cos(ang), np.sin(ang)], axis=-1)
        near = xy[:, None, :] + ROBOT_RADIUS * unit
        far = xy[:, None, :] + (ROBOT_RADIUS + self.scene.proximity_range) * unit
        return np.stack([near, far], axis=2).reshape(-1, 2, 2)

    def _camera_fields(self, xy: np.ndarray, th: np.ndarray) -> np.ndarray:
        """Each robot's camera field as a closed polyline: a disc, or a cone's outline."""
        s = self.scene
        if s.camera_fov >= FULL_CIRCLE:
            a = np.linspace(0.0, 2 * math.pi, CIRCLE_SEGMENTS + 1)[None, :] + 0 * th[:, None]
            return xy[:, None, :] + s.camera_range * np.stack([np.cos(a), np.sin(a)], -1)
        a = (
            th[:, None]
            + np.linspace(-s.camera_fov / 2, s.camera_fov / 2, CIRCLE_SEGMENTS + 1)[None, :]
        )
        arc = xy[:, None, :] + s.camera_range * np.stack([np.cos(a), np.sin(a)], -1)
        return np.concatenate([xy[:, None, :], arc, xy[:, None, :]], axis=1)
