"""The Rerun observer: logs one trial (arena, items, robots, time series) into one recording.

Only the :class:`~epuck_swarm.backends.Backend` protocol is read, so both backends are shown
alike.

Entities (lengths in cells, on the ``step`` sequence timeline):

- ``/world``: a y-flip so that north is up; the kind legend (P, NP) as annotation context.
- ``/world/arena``, ``/world/sinks``: static outline and sink boxes.
- ``/world/items/<i>_<j>``: the items of one tile of a ``TILES_PER_SIDE``-square split of
  the lattice, logged at step 0 and again at each step a cell of the tile changes, so a
  picked-up item is gone from that step on at the cost of re-logging one tile.
- ``/world/robots``: robot discs (class id per state or role, legend at this entity), with
  ``/world/robots/heading`` arrows; ``/world/carried``: the carried items.

  Robot frames and tile versions are gathered and sent as columns (one ``send_columns`` per
  entity for up to ``BUFFER_STEPS`` steps; live targets also flush every ``LIVE_LATENCY``
  seconds): for the robots far cheaper than one ``log`` per entity and step.
- ``/world/detail/*`` (detail only): proximity rays (full range), camera fields, dance
  broadcasts (communication disc and advertised site vector) and remembered site vectors.
- ``/series/foraging/{E_P,E_NP,tau}`` and ``/series/state/<name>``: scalars at the
  recorder period, at step 0 and at the last step.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from dataclasses import dataclass, field
from operator import attrgetter
from typing import TYPE_CHECKING, Any

import numpy as np

from ..contract import Kind
from .scene import (
    ARENA,
    ARENA_COLOR,
    BUFFER_STEPS,
    CAMERA,
    CAMERA_COLOR,
    CARRIED,
    CARRIED_RADIUS,
    CIRCLE_SEGMENTS,
    DANCE_COLOR,
    DANCE_SITES,
    DANCES,
    DETAIL_WIDTH,
    FORAGING,
    FULL_CIRCLE,
    HEADING_LENGTH,
    HEADINGS,
    ITEMS,
    KIND_COLORS,
    LED_RADIUS,
    LEDS,
    LIVE_LATENCY,
    PALETTE,
    RAY_COLOR,
    RAYS,
    ROBOT_RADIUS,
    ROBOTS,
    SINKS,
    SITE_COLOR,
    SITES,
    STATES,
    TILES_PER_SIDE,
    TIMELINE,
    WORLD,
    lit_leds,
)

if TYPE_CHECKING:
    from ..trial import Trial
    from .session import RerunSession


@dataclass
class _Frames:
    """Robot frames gathered for one ``send_columns`` per entity."""

    steps: list[int] = field(default_factory=list)
    xy: list[np.ndarray] = field(default_factory=list)
    heading: list[np.ndarray] = field(default_factory=list)
    ids: list[np.ndarray] = field(default_factory=list)
    carried_xy: list[np.ndarray] = field(default_factory=list)
    carried_ids: list[np.ndarray] = field(default_factory=list)
    leds: list[np.ndarray] = field(default_factory=list)
    led_colors: list[np.ndarray] = field(default_factory=list)


def _circle(radius: float) -> np.ndarray:
    a = np.linspace(0.0, 2 * math.pi, CIRCLE_SEGMENTS + 1)
    return radius * np.column_stack([np.cos(a), np.sin(a)])


class RerunObserver:
    """Logs one trial into one recording (see the module docstring for the entities).

    Args:
        session: the :class:`RerunSession` that owns the target and the options.
    """

    def __init__(self, session: RerunSession):
        self.session = session
        self.rr = session.rr
        self.rec: Any = None
        self._classes: dict[str, int] = {}  # state (or role) name -> class id
        self._series: set[str] = set()  # series entities given a name and colour
        self._lattice: np.ndarray | None = None
        self._tile = 1
        self._start = np.zeros((0, 2))
        self._last_swarm = self._last_series = -1
        self._frames = _Frames()
        self._tile_frames: dict[str, tuple[list, list, list]] = {}  # path -> steps, xy, ids
        self._now = 0  # the step being logged
        self._sent = 0.0  # perf_counter of the last send of frames
        self._live = session.target.mode != "save"
        self._names = attrgetter(session.color_by)
        self._lights = False  # whether any robot has lit an LED (then LEDs are logged)

    # --- Observer protocol -------------------------------------------------------------

    def start(self, trial: Trial) -> None:
        """Open the recording, log the static scene and step 0."""
        self.rec = self.session.open(trial)
        self._static_scene(trial)
        self.rec.set_time(TIMELINE, sequence=trial.t)
        self._now = trial.t
        lattice = np.asarray(trial.backend.lattice())
        self._lattice = lattice.copy()
        self._tile = max(1, math.ceil(trial.world.size / TILES_PER_SIDE))
        n_tiles = math.ceil(trial.world.size / self._tile)
        for i in range(n_tiles):
            for j in range(n_tiles):
                self._log_tile(i, j, lattice, skip_empty=True)
        self._start = np.asarray(trial.backend.poses())[:, :2].copy()
        self._log_swarm(trial)
        self._log_series(trial)

    def after_step(self, trial: Trial) -> None:
        """Log changed item tiles; robots every ``every`` steps; scalars on the period."""
        self.rec.set_time(TIMELINE, sequence=trial.t)
        self._now = trial.t
        self._log_items(trial)
        if trial.t % self.session.every == 0:
            self._log_swarm(trial)
        if trial.t % trial.plan.record_every == 0:
            self._log_series(trial)

    def finish(self, trial: Trial) -> None:
        """Log the last step if it was off the periods, then flush the recording."""
        self.rec.set_time(TIMELINE, sequence=trial.t)
        if self._last_swarm != trial.t:
            self._log_swarm(trial)
        if self._last_series != trial.t:
            self._log_series(trial)
        self._send_frames()
        self.session.close(self.rec)

    # --- the scene ---------------------------------------------------------------------

    def _static_scene(self, trial: Trial) -> None:
        rr, rec, size = self.rr, self.rec, trial.world.size
        rec.log(WORLD, rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)
        rec.log(
            WORLD,
            rr.AnnotationContext(
                [
                    rr.AnnotationInfo(id=int(k), label=k.name, color=c)
                    for k, c in KIND_COLORS.items()
                ]
            ),
            static=True,
        )
        outline = [[0, 0], [size, 0], [size, size], [0, size], [0, 0]]
        rec.log(ARENA, rr.LineStrips2D([outline], colors=[ARENA_COLOR]), static=True)
        sinks = trial.world.sinks
        rec.log(
            SINKS,
            rr.Boxes2D(
                mins=[[s.x0, s.y0] for s in sinks],
                sizes=[[s.x1 - s.x0, s.y1 - s.y0] for s in sinks],
                class_ids=[int(s.kind) for s in sinks],
                labels=[f"{s.kind.name} sink" for s in sinks],
            ),
            static=True,
        )
        rec.log(ROBOTS, rr.Points2D.from_fields(radii=ROBOT_RADIUS), static=True)
        rec.log(CARRIED, rr.Points2D.from_fields(radii=CARRIED_RADIUS), static=True)
        rec.log(LEDS, rr.Points2D.from_fields(radii=LED_RADIUS), static=True)

    def _log_tile(self, i: int, j: int, lattice: np.ndarray, skip_empty: bool = False) -> None:
        ts = self._tile
        block = lattice[i * ts : (i + 1) * ts, j * ts : (j + 1) * ts]
        xs, ys = np.nonzero(block)
        if skip_empty and xs.size == 0:
            return
        pos = np.column_stack([xs + i * ts + 0.5, ys + j * ts + 0.5]).astype(np.float32)
        steps, positions, ids = self._tile_frames.setdefault(f"{ITEMS}/{i}_{j}", ([], [], []))
        steps.append(self._now)
        positions.append(pos)
        ids.append(block[xs, ys].astype(np.uint16))

    def _log_items(self, trial: Trial) -> None:
        assert self._lattice is not None  # set by start()
        lattice = np.asarray(trial.backend.lattice())
        changed = np.flatnonzero(lattice != self._lattice)
        if changed.size == 0:
            return
        size, ts = lattice.shape[1], self._tile
        xs, ys = changed // size, changed % size
        tiles = np.unique((xs // ts) * size + ys // ts)
        for tile in tiles.tolist():
            self._log_tile(tile // size, tile % size, lattice)
        self._lattice.flat[changed] = lattice.flat[changed]

    def _class_ids(self, names: list[str]) -> np.ndarray:
        classes = self._classes
        new = set(names).difference(classes)
        for n in sorted(new):
            classes[n] = len(classes)
        if new:
            self.rec.log(
                ROBOTS,
                self.rr.AnnotationContext(
                    [
                        self.rr.AnnotationInfo(id=i, label=n, color=PALETTE[i % len(PALETTE)])
                        for n, i in classes.items()
                    ]
                ),
                static=True,
            )
        return np.fromiter(map(classes.__getitem__, names), dtype=np.uint16, count=len(names))

    def _log_swarm(self, trial: Trial) -> None:
        pose = np.asarray(trial.backend.poses())
        xy, th = pose[:, :2].astype(np.float32), pose[:, 2]
        head = np.column_stack([np.cos(th), np.sin(th)]).astype(np.float32)
        carried = np.asarray(trial.backend.carried())
        held = carried != Kind.NOTHING
        f = self._frames
        f.steps.append(trial.t)
        f.xy.append(xy)
        f.heading.append(head * HEADING_LENGTH)
        f.ids.append(self._class_ids(list(map(self._names, trial.controllers))))
        f.carried_xy.append(xy[held] + head[held] * ROBOT_RADIUS)
        f.carried_ids.append(carried[held].astype(np.uint16))
        lights, colors = lit_leds(trial.controllers, pose[:, :2], th)
        f.leds.append(lights)
        f.led_colors.append(colors)
        if self.session.detail:
            self._log_detail(trial, pose[:, :2], th)
        self._last_swarm = trial.t
        if len(f.steps) >= BUFFER_STEPS or (
            self._live and time.perf_counter() - self._sent >= LIVE_LATENCY
        ):
            self._send_frames()

    def _send_frames(self) -> None:
        """Send the gathered robot frames and tile versions, one ``send_columns`` per entity."""
        f, rr = self._frames, self.rr
        for path, (steps, positions, tile_ids) in self._tile_frames.items():
            self.rec.send_columns(
                path,
                indexes=[rr.TimeColumn(TIMELINE, sequence=steps)],
                columns=rr.Points2D.columns(
                    positions=np.concatenate(positions).reshape(-1, 2),
                    class_ids=np.concatenate(tile_ids),
                ).partition([len(a) for a in tile_ids]),
            )
        self._tile_frames = {}
        self._sent = time.perf_counter()
        if not f.steps:
            return
        index = [rr.TimeColumn(TIMELINE, sequence=f.steps)]
        n = [len(a) for a in f.xy]
        xy, ids = np.concatenate(f.xy), np.concatenate(f.ids)
        self.rec.send_columns(
            ROBOTS,
            indexes=index,
            columns=rr.Points2D.columns(positions=xy, class_ids=ids).partition(n),
        )
        self.rec.send_columns(
            HEADINGS,
            indexes=index,
            columns=rr.Arrows2D.columns(
                origins=xy, vectors=np.concatenate(f.heading), class_ids=ids
            ).partition(n),
        )
        self.rec.send_columns(
            CARRIED,
            indexes=index,
            columns=rr.Points2D.columns(
                positions=np.concatenate(f.carried_xy).reshape(-1, 2),
                class_ids=np.concatenate(f.carried_ids),
            ).partition([len(a) for a in f.carried_ids]),
        )
        if any(len(a) for a in f.leds) or self._lights:
            self._lights = True  # once an LED was lit, every frame says which are
            self.rec.send_columns(
                LEDS,
                indexes=index,
                columns=rr.Points2D.columns(
                    positions=np.concatenate(f.leds).reshape(-1, 2),
                    colors=np.concatenate(f.led_colors).reshape(-1, 3),
                ).partition([len(a) for a in f.leds]),
            )
        self._frames = _Frames()

    def _log_detail(self, trial: Trial, xy: np.ndarray, th: np.ndarray) -> None:
        rr, rec = self.rr, self.rec
        sensors = trial.plan.engine.sensors
        ang = th[:, None] + np.asarray(sensors.bearings)[None, :]
        unit = np.stack([np.cos(ang), np.sin(ang)], axis=-1)  # (n, 8, 2)
        near = xy[:, None, :] + ROBOT_RADIUS * unit
        far = xy[:, None, :] + (ROBOT_RADIUS + sensors.proximity_range) * unit
        rays = np.stack([near, far], axis=2).reshape(-1, 2, 2)
        rec.log(RAYS, rr.LineStrips2D(rays, radii=DETAIL_WIDTH, colors=[RAY_COLOR]))
        if sensors.camera_fov >= FULL_CIRCLE:
            fields = xy[:, None, :] + _circle(sensors.camera_range)[None]
        else:
            a = (
                th[:, None]
                + np.linspace(-sensors.camera_fov / 2, sensors.camera_fov / 2, CIRCLE_SEGMENTS + 1)[
                    None, :
                ]
            )
            arc = xy[:, None, :] + sensors.camera_range * np.stack([np.cos(a), np.sin(a)], -1)
            fields = np.concatenate([xy[:, None, :], arc, xy[:, None, :]], axis=1)
        rec.log(CAMERA, rr.LineStrips2D(fields, radii=DETAIL_WIDTH, colors=[CAMERA_COLOR]))
        # Any broadcast draws its communication disc; a payload that advertises a place
        # relative to its sender (a ``site_offset``, as the honey bee's dance) its arrow too.
        senders = [
            (i, a.broadcast)
            for i, a in enumerate(trial.actions)
            if a.broadcast is not None and i < len(xy)
        ]
        idx = np.array([i for i, _ in senders], dtype=np.int64)
        sited = [
            (i, off) for i, m in senders if (off := getattr(m, "site_offset", None)) is not None
        ]
        if idx.size:
            discs = xy[idx][:, None, :] + _circle(sensors.comm_radius)[None]
            rec.log(DANCES, rr.LineStrips2D(discs, radii=DETAIL_WIDTH, colors=[DANCE_COLOR]))
        else:  # an empty batch is not written at all: clear, or the last dance stays drawn
            rec.log(DANCES, rr.Clear(recursive=False))
        if sited:
            at = np.array([i for i, _ in sited], dtype=np.int64)
            offsets = np.array([o for _, o in sited], dtype=float).reshape(-1, 2)
            rec.log(DANCE_SITES, rr.Arrows2D(origins=xy[at], vectors=offsets, colors=[DANCE_COLOR]))
        else:
            rec.log(DANCE_SITES, rr.Clear(recursive=False))
        known = [
            (i, s)
            for i, c in enumerate(trial.controllers)
            if (s := getattr(c, "site", None)) is not None and i < len(xy)
        ]
        idx = np.array([i for i, _ in known], dtype=np.int64)
        sites = np.array([s for _, s in known], dtype=float).reshape(-1, 2)
        if idx.size:  # a site is in the robot's PI frame: origin at its start, compass axes
            rec.log(
                SITES,
                rr.Arrows2D(
                    origins=xy[idx], vectors=self._start[idx] + sites - xy[idx], colors=[SITE_COLOR]
                ),
            )
        else:
            rec.log(SITES, rr.Clear(recursive=False))

    # --- time series -------------------------------------------------------------------

    def _scalar(self, path: str, value: float, name: str, color: Any = None) -> None:
        if path not in self._series:
            self._series.add(path)
            self.rec.log(
                path,
                self.rr.SeriesLines(names=name, colors=None if color is None else [color]),
                static=True,
            )
        self.rec.log(path, self.rr.Scalars(value))

    def _log_series(self, trial: Trial) -> None:
        led = trial.backend.ledger
        self._scalar(f"{FORAGING}/E_P", led.efficiency(Kind.P), "E_P", KIND_COLORS[Kind.P])
        self._scalar(f"{FORAGING}/E_NP", led.efficiency(Kind.NP), "E_NP", KIND_COLORS[Kind.NP])
        self._scalar(f"{FORAGING}/tau", trial.tau, "tau")
        counts = Counter(c.state for c in trial.controllers)
        n = max(1, len(trial.controllers))
        known = {p.rsplit("/", 1)[1] for p in self._series if p.startswith(STATES)}
        by_state = self.session.color_by == "state"
        for state in sorted(known | set(counts)):
            color = (
                PALETTE[self._classes[state] % len(PALETTE)]
                if by_state and state in self._classes
                else None
            )
            self._scalar(f"{STATES}/{state}", counts.get(state, 0) / n, state, color)
        self._last_series = trial.t
