"""Perceptions for the grid backend, built for the whole swarm at once.

The sensing is a few numpy gathers over all robots; the per-robot Python work is only the
assembly of the Perception from ready-made pieces: distance-sensor readings shared by every
robot that reads the same, precomputed Detection objects and cached beacons. A robot whose
whole neighbourhood, cell, heading and load are as they were last step, and that hears no
message, gets last step's Perception object again: Perceptions are immutable, so this is
safe, and it makes blocked robots almost free.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ..contract import Beacon, Kind, Message, Perception
from ..navigation import wrap
from .grid_tables import (
    CAMERA_KINDS,
    EDGE_EPS,
    N_DIR,
    SENSOR_DIRECTIONS,
    occluded,
    wrap_array,
)

if TYPE_CHECKING:
    from .grid import GridBackend

_KINDS = tuple(Kind(v) for v in range(len(Kind)))
_N_SENSORS = len(SENSOR_DIRECTIONS)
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
        #: (proximity, proximity_kinds) by reading code (see :meth:`_reading_codes`).
        self._readings: dict[int, tuple[tuple[float, ...], tuple[Kind, ...]]] = {}
        base = (t.steps + 1) * len(Kind)
        exact = base ** _N_SENSORS * 2 < 2 ** 62  # else Python ints: no int64 overflow
        self._code_weights = np.array([base ** j for j in range(_N_SENSORS)],
                                      dtype=np.int64 if exact else object)
        self._beacons: dict[int, tuple[Beacon, Beacon]] = {}
        self._centres = np.array([backend.world.sink(k).centre for k in (Kind.P, Kind.NP)])
        self._zones = [backend.sink_zone(k) for k in (Kind.P, Kind.NP)]

    def build(self) -> list[Perception]:
        """This step's Perceptions, index = robot id."""
        b = self.b
        t = b.tables
        loc, h, carry = b._loc, b._h, b._carry
        n = loc.size
        steps, rays = b.scan_all()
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
        # distance sensors: sensor j reads the scan along absolute direction sd[:, j]
        rows = np.arange(ch.size)[:, None]
        sd = (h[:, None] + SENSOR_DIRECTIONS[None, :]) % N_DIR
        s_j = steps[rows, sd]
        prox = t.proximity_reading[sd, s_j]
        seen = prox > 0
        s_j *= seen
        kind_j = rays[rows, sd, np.maximum(s_j - 1, 0)] * seen
        noisy = sensors.proximity_noise > 0
        if noisy:
            prox = np.clip(prox + b._rng.normal(0.0, sensors.proximity_noise, prox.shape), 0, 1)
            noisy_readings = prox.tolist()
            kinds_of = kind_j.tolist()
        # the readings are a function of (s_j, kind_j) and the heading's parity (diagonal
        # scans are longer), so noise-free ones are built once per code and shared
        rcode = ((s_j * len(Kind) + kind_j) @ self._code_weights * 2 + (h & 1)).tolist()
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
        start = b._start[ch]
        pos = (cells - start).astype(float)
        px, py = pos[:, 0].tolist(), pos[:, 1].tolist()
        carry = b._carry[ch].tolist()
        hl = h.tolist()
        readings, beacons, prev = self._readings, self._beacons, self._prev
        if len(readings) > b.options.reading_cache:
            readings.clear()
        get_msg = messages.get
        make = tuple.__new__  # new_perception, without the call: Perception is a NamedTuple
        get_beacons, beacon_pair = beacons.get, self._beacon_pair
        for a, (i, rc, bk, lc, ca, x, y, hh, lo, hi) in enumerate(zip(
                ch.tolist(), rcode, bkey, lcode, carry, px, py, hl, bounds[:-1], bounds[1:],
                strict=True)):
            if noisy:
                reading = (tuple(noisy_readings[a]), tuple(map(_KINDS.__getitem__, kinds_of[a])))
            else:
                reading = readings.get(rc)
                if reading is None:
                    reading = readings[rc] = (tuple(prox[a].tolist()),
                                              tuple(map(_KINDS.__getitem__, kind_j[a].tolist())))
            bp, bnp = get_beacons(bk) or beacon_pair(bk)
            prev[i] = make(Perception, (reading[0], reading[1], tuple(dets[lo:hi]),
                                        _LOADABLE[lc], bp, bnp, _KINDS[ca], (x, y), _HEADING[hh],
                                        get_msg(i, ())))

    def _beacon_pair(self, key: int) -> tuple[Beacon, Beacon]:
        """The (P, NP) beacons at flat cell and heading ``key = loc * 8 + h``, cached.

        Computed one at a time: after the first steps only a few robots a step stand on a
        (cell, heading) not seen before, too few to pay for a vectorised pass.
        """
        t = self.b.tables
        loc, h = divmod(key, N_DIR)
        x, y = loc // t.width - t.pad, loc % t.width - t.pad
        heading = h * (math.pi / 4)
        pair = []
        for (lo_x, hi_x, lo_y, hi_y), (cx, cy) in zip(self._zones, self._centres.tolist(),
                                                      strict=True):
            dx, dy = cx - (x + 0.5), cy - (y + 0.5)
            bearing = wrap(math.atan2(dy, dx) - heading)
            pair.append(Beacon(bearing, math.hypot(dx, dy),
                               lo_x <= x <= hi_x and lo_y <= y <= hi_y))
        self._beacons[key] = pair = (pair[0], pair[1])
        return pair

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
