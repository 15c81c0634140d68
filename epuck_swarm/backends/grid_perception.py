"""Perceptions for the grid backend, built for the whole swarm at once.

The sensing is a few numpy gathers over all robots; the per-robot Python work is only the
assembly of the Perception from ready-made pieces (cached kind tuples, precomputed Detection
objects, cached beacons). A robot whose whole neighbourhood, cell, heading and load are as
they were last step, and that hears no message, gets last step's Perception object again:
Perceptions are immutable, so this is safe, and it makes blocked robots almost free.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ..contract import Beacon, Kind, Message, Perception, new_perception
from .grid_tables import (
    CAMERA_KINDS,
    EDGE_EPS,
    N_DIR,
    SENSOR_DIRECTIONS,
    linear_reading,
    occluded,
    wrap_array,
)

if TYPE_CHECKING:
    from .grid import GridBackend

_KINDS = tuple(Kind(v) for v in range(len(Kind)))
_BASE = len(Kind)
_CODE_WEIGHTS = _BASE ** np.arange(len(SENSOR_DIRECTIONS), dtype=np.int64)
_LOADABLE = (frozenset(), frozenset({Kind.P}), frozenset({Kind.NP}),
             frozenset({Kind.P, Kind.NP}))
_HEADING = [float(a) for a in wrap_array(np.arange(N_DIR) * (math.pi / 4))]


class PerceptionBuilder:
    """Builds (or reuses) every robot's Perception from a :class:`GridBackend`'s state."""

    def __init__(self, backend: GridBackend):
        self.b = backend
        n = backend.n_robots
        t = backend.tables
        self._prev: list[Perception | None] = [None] * n
        self._prev_loc = np.full(n, -1, dtype=np.int64)
        self._prev_h = np.full(n, -1, dtype=np.int64)
        self._prev_carry = np.full(n, -1, dtype=np.int8)
        self._prev_win = np.zeros((n, t.camera_offsets.size), dtype=np.int8)
        self._prev_rays = np.zeros((n, N_DIR, t.steps), dtype=np.int8)
        self._prev_msg = np.zeros(n, dtype=bool)
        self._kinds: dict[int, tuple[Kind, ...]] = {}
        self._beacons: dict[int, tuple[Beacon, Beacon]] = {}
        self._centres = np.array([backend.world.sink(k).centre for k in (Kind.P, Kind.NP)])

    def build(self) -> list[Perception]:
        """This step's Perceptions, index = robot id."""
        b = self.b
        t = b.tables
        loc, h, carry = b._loc, b._h, b._carry
        n = loc.size
        steps, rays = b._scan(loc)
        win = b._flat[loc[:, None] + t.camera_offsets[None, :]]
        messages = self._messages()
        changed = ((loc != self._prev_loc) | (h != self._prev_h) | (carry != self._prev_carry)
                   | self._prev_msg | (win != self._prev_win).any(axis=1)
                   | (rays != self._prev_rays).reshape(n, -1).any(axis=1))
        if b.engine.sensors.proximity_noise > 0:
            changed[:] = True
        had_msg = np.zeros(n, dtype=bool)
        if messages:
            had_msg[list(messages)] = True
            changed |= had_msg
        ch = np.flatnonzero(changed)
        if ch.size:
            self._rebuild(ch, steps[ch], rays[ch], win[ch], messages)
        self._prev_loc[:] = loc
        self._prev_h[:] = h
        self._prev_carry[:] = carry
        self._prev_win[:] = win
        self._prev_rays[:] = rays
        self._prev_msg = had_msg
        return list(self._prev)

    def _rebuild(self, ch: np.ndarray, steps: np.ndarray, rays: np.ndarray, win: np.ndarray,
                 messages: dict[int, tuple[Message, ...]]) -> None:
        b = self.b
        t = b.tables
        sensors = b.engine.sensors
        h = b._h[ch]
        loc = b._loc[ch]
        first = np.maximum(steps - 1, 0)
        hit_kind = np.take_along_axis(rays, first[..., None], axis=2)[..., 0]
        hit_kind[steps == 0] = 0
        k_abs = linear_reading(steps, sensors.proximity_range)
        sd = (h[:, None] + SENSOR_DIRECTIONS[None, :]) % N_DIR
        prox = np.take_along_axis(k_abs, sd, axis=1)
        pk = np.take_along_axis(hit_kind, sd, axis=1).astype(np.int64)
        pk[prox <= 0] = 0
        if sensors.proximity_noise > 0:
            prox = np.clip(prox + b._rng.normal(0.0, sensors.proximity_noise, prox.shape), 0, 1)
        kcode = (pk @ _CODE_WEIGHTS).tolist()
        adjacent = rays[:, :, 0]
        lcode = ((adjacent == Kind.P).any(axis=1).astype(np.int64)
                 + 2 * (adjacent == Kind.NP).any(axis=1)).tolist()
        # camera: occupied cells in range whose sight line crosses no occupied cell
        visible = (win >= Kind.P) & (win <= Kind.ROBOT) & ~occluded(win != 0, t.sight_masks)
        if not t.camera_fov.all():
            visible &= t.camera_fov[h]
        r, j = np.nonzero(visible)
        m = t.camera_offsets.size
        codes = (h[r] * m + j) * len(CAMERA_KINDS) + (win[r, j].astype(np.int64) - 1)
        dets = t.detections[codes].tolist()
        bounds = np.concatenate([[0], np.cumsum(np.bincount(r, minlength=ch.size))]).tolist()
        # beacons and path integration
        cells = np.stack([loc // t.width - t.pad, loc % t.width - t.pad], axis=1)
        bkey = (loc * N_DIR + h).tolist()
        if len(self._beacons) > b.options.beacon_cache:
            self._beacons.clear()
        missing = [i for i, k in enumerate(bkey) if k not in self._beacons]
        if missing:
            self._add_beacons(missing, cells, h, bkey)
        start = b._start[ch]
        pos = (cells - start).astype(float).tolist()
        prox_l = prox.tolist()
        carry = b._carry[ch].tolist()
        hl = h.tolist()
        kinds_cache, beacons, prev = self._kinds, self._beacons, self._prev
        missing_kinds = [c for c in set(kcode) if c not in kinds_cache]
        for c in missing_kinds:
            kinds_cache[c] = tuple(_KINDS[(c // _BASE ** s) % _BASE]
                                   for s in range(len(SENSOR_DIRECTIONS)))
        get_msg = messages.get
        make = new_perception
        for i, kc, bk, pr, lc, ca, ps, hh, lo, hi in zip(
                ch.tolist(), kcode, bkey, prox_l, lcode, carry, pos, hl, bounds[:-1],
                bounds[1:], strict=True):
            bp, bnp = beacons[bk]
            prev[i] = make(tuple(pr), kinds_cache[kc], tuple(dets[lo:hi]), _LOADABLE[lc], bp,
                           bnp, _KINDS[ca], tuple(ps), _HEADING[hh], get_msg(i, ()))

    def _add_beacons(self, missing: list[int], cells: np.ndarray, h: np.ndarray,
                     keys: list[int]) -> None:
        c = cells[missing].astype(float) + 0.5
        heading = h[missing] * (math.pi / 4)
        vec = self._centres[None, :, :] - c[:, None, :]  # (k, 2 sinks, 2)
        bearing = wrap_array(np.arctan2(vec[..., 1], vec[..., 0]) - heading[:, None]).tolist()
        dist = np.hypot(vec[..., 0], vec[..., 1]).tolist()
        at_p = self.b.at_sink(Kind.P, cells[missing]).tolist()
        at_np = self.b.at_sink(Kind.NP, cells[missing]).tolist()
        for a, i in enumerate(missing):
            self._beacons[keys[i]] = (Beacon(bearing[a][0], dist[a][0], at_p[a]),
                                      Beacon(bearing[a][1], dist[a][1], at_np[a]))

    def _messages(self) -> dict[int, tuple[Message, ...]]:
        """Last step's broadcasts as heard by every robot within the radius, by receiver."""
        out = self.b.take_outbox()
        if not out:
            return {}
        b = self.b
        c = b.cells().astype(float)
        heading = b._h * (math.pi / 4)
        radius = b.engine.sensors.comm_radius
        inbox: dict[int, list[Message]] = {}
        for sender, dance in out:
            vec = c[sender] - c
            dist = np.hypot(vec[:, 0], vec[:, 1])
            near = dist <= radius + EDGE_EPS
            near[sender] = False
            rec = np.flatnonzero(near)
            if not rec.size:
                continue
            bearing = wrap_array(np.arctan2(vec[rec, 1], vec[rec, 0]) - heading[rec]).tolist()
            for r, be, d in zip(rec.tolist(), bearing, dist[rec].tolist(), strict=True):
                inbox.setdefault(r, []).append(Message(dance, be, d))
        return {r: tuple(v) for r, v in inbox.items()}
