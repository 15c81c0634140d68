"""Perceptions for the grid backend, built for the whole swarm at once.

The sensing is a few compiled passes over all robots (:mod:`.grid_kernels`); the per-robot
Python work is only the assembly of the Perception from ready-made pieces: kinds tuples
shared by every robot that sees the same kinds, precomputed Detection objects and cached
beacons. A robot whose whole neighbourhood, cell, heading and load are as they were last
step, and that hears no message, gets last step's Perception object again: Perceptions are
immutable, so this is safe, and it makes blocked robots almost free.
"""

from __future__ import annotations

import math
from collections import deque
from itertools import repeat
from operator import sub
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from ..angles import wrap, wrap_array
from ..contract import PROXIMITY_BEARINGS, Beacon, Kind, Message, Perception
from . import grid_kernels
from .grid_tables import CAMERA_KINDS, N_DIR, SENSOR_DIRECTIONS
from .mechanics import deliver, deliver_arrays

_new_tuple = tuple.__new__  # Perception is a NamedTuple: made from its fields in order
#: Largest (cell, heading) key space kept as a dense slot table (int32: 64 MB at this size,
#: Lambda up to about 1,400); larger arenas keep their beacons in dicts.
DENSE_BEACON_KEYS = 16 * 2**20

if TYPE_CHECKING:
    from .grid import GridBackend

_KINDS = tuple(Kind(v) for v in range(len(Kind)))
_N_SENSORS = len(SENSOR_DIRECTIONS)
#: Bit of each kind in a loadable code (an index of ``_LOADABLE``): P 1, NP 2, others 0.
_LOADABLE_BIT = np.array(
    [{Kind.P: 1, Kind.NP: 2}.get(Kind(v), 0) for v in range(len(Kind))], dtype=np.int64
)
#: Digit weights of a sensor-kinds code: one base-5 digit (a Kind) per distance sensor.
_KIND_WEIGHTS = len(Kind) ** np.arange(_N_SENSORS, dtype=np.int64)
_LOADABLE: tuple[frozenset[Kind], ...] = (
    frozenset(),
    frozenset({Kind.P}),
    frozenset({Kind.NP}),
    frozenset({Kind.P, Kind.NP}),
)
_HEADING = [float(a) for a in wrap_array(np.arange(N_DIR) * (math.pi / 4))]


def _scan_readings(
    b: GridBackend,
    loc: np.ndarray,
    h: np.ndarray,
    steps: np.ndarray,
    hit: np.ndarray,
    first: np.ndarray,
) -> tuple[np.ndarray, ...]:
    """The compiled readings (proximity, kinds, camera rows) of the robots at ``loc``.

    One call for both paths through a step: the per-robot Perceptions and the swarm's
    Senses read the same kernel with the same tables.
    """
    t = b.tables
    return grid_kernels.readings(
        b._flat,
        loc,
        h,
        steps,
        hit,
        first,
        SENSOR_DIRECTIONS,
        t.proximity_reading,
        _KIND_WEIGHTS,
        _LOADABLE_BIT,
        t.camera_offsets,
        t.sight_start,
        t.sight_cells,
        t.camera_fov,
        len(CAMERA_KINDS),
    )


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
        self._prev_rays = np.zeros((n, N_DIR * t.steps), dtype=np.int8)
        self._prev_msg = np.zeros(n, dtype=bool)
        #: The proximity_kinds tuples by kinds code (see ``_readings``).
        self._proximity_kinds: dict[int, tuple[Kind, ...]] = {}
        #: The P and the NP sink's Beacon by ``loc * 8 + heading``: a dense table of slots
        #: into object arrays where it fits (a gather per step, no Python per robot), else
        #: dicts.
        keys = t.width * t.width * N_DIR
        self._slot = np.full(keys, -1, dtype=np.int32) if keys <= DENSE_BEACON_KEYS else None
        self._beacon_p: dict[int, Beacon] | np.ndarray = (
            {} if self._slot is None else np.empty(1024, dtype=object)
        )
        self._beacon_np: dict[int, Beacon] | np.ndarray = (
            {} if self._slot is None else np.empty(1024, dtype=object)
        )
        self._n_beacons = 0
        self._centres = np.array([backend.world.sink(k).centre for k in (Kind.P, Kind.NP)])
        self._zones = [backend.sink_zone(k) for k in (Kind.P, Kind.NP)]

    def build(self) -> list[Perception | None]:
        """This step's Perceptions, index = robot id."""
        b = self.b
        t = b.tables
        loc, h, carry = b._loc, b._h, b._carry
        n = loc.size
        steps, hit, first = b.scan_all()
        messages = self._messages()
        had_msg = np.zeros(n, dtype=bool)
        if messages:
            had_msg = np.fromiter(map(bool, messages), dtype=bool, count=n)
        force = self._prev_msg | had_msg
        if b.engine.sensors.proximity_noise > 0:
            force[:] = True
        changed = grid_kernels.changed(
            b._flat,
            loc,
            h,
            carry,
            force,
            t.ray_offsets,
            t.camera_offsets,
            self._prev_loc,
            self._prev_h,
            self._prev_carry,
            self._prev_rays,
            self._prev_win,
        )
        ch = np.flatnonzero(changed)
        if ch.size:
            self._rebuild(ch, steps[ch], hit[ch], first[ch], messages)
        self._prev_msg = had_msg
        return list(self._prev)

    def _rebuild(
        self,
        ch: np.ndarray,
        steps: np.ndarray,
        hit: np.ndarray,
        first: np.ndarray,
        messages: list[tuple[Message, ...]],
    ) -> None:
        b = self.b
        t = b.tables
        sensors = b.engine.sensors
        h = b._h[ch]
        loc = b._loc[ch]
        prox, kind_j, code, lcode, codes, counts = _scan_readings(b, loc, h, steps, hit, first)
        if sensors.proximity_noise > 0:
            prox = np.clip(prox + b._rng.normal(0.0, sensors.proximity_noise, prox.shape), 0, 1)
            proximity = list(map(tuple, prox.tolist()))
            proximity_kinds = [tuple(map(_KINDS.__getitem__, row)) for row in kind_j.tolist()]
        else:
            proximity, proximity_kinds = self._readings(kind_j, code, prox)
        # camera: the visible cells' ready-made Detections, row by row
        dets = t.detections[codes].tolist()
        bounds = np.concatenate([[0], np.cumsum(counts)]).tolist()
        camera = list(map(tuple, map(dets.__getitem__, map(slice, bounds[:-1], bounds[1:]))))
        # beacons and path integration
        cells = t.cells(loc)
        sink_p, sink_np = self._beacons(loc * N_DIR + h)
        pos = (cells - b._start[ch]).astype(float)
        robots = ch.tolist()
        heard = map(messages.__getitem__, robots) if messages else repeat((), len(robots))
        # Every field as a column, zipped into rows in the Perception's field order and made
        # into Perceptions, all at C speed: this is most of the grid backend's sensing.
        fields = zip(
            proximity,
            proximity_kinds,
            camera,
            map(_LOADABLE.__getitem__, lcode.tolist()),
            sink_p,
            sink_np,
            map(_KINDS.__getitem__, b._carry[ch].tolist()),
            zip(pos[:, 0].tolist(), pos[:, 1].tolist(), strict=True),
            map(_HEADING.__getitem__, h.tolist()),
            heard,
            proximity,  # the raw readings: k itself, the grid's sensors being linear
            repeat(PROXIMITY_BEARINGS, len(robots)),
            repeat(None, len(robots)),  # no senses beyond these on the grid
            strict=True,
        )
        deque(
            map(self._prev.__setitem__, robots, map(_new_tuple, repeat(Perception), fields)),
            maxlen=0,
        )

    def _readings(
        self, kind_j: np.ndarray, code: np.ndarray, prox: np.ndarray
    ) -> tuple[list, list]:
        """The noise-free proximity and proximity_kinds tuples of the rebuilt robots.

        The kinds tuples are shared by every robot that sees the same kinds (``code``, one
        base-5 digit per sensor), because tuples of Enum members are slow to build; the
        readings are cheaper to build afresh than to look up.
        """
        code_list = code.tolist()
        cache = self._proximity_kinds
        kinds = list(map(cache.get, code_list))
        if None in kinds:
            rows = [a for a, v in enumerate(kinds) if v is None]
            for a, row in zip(rows, kind_j[rows].tolist(), strict=True):
                cache[code_list[a]] = tuple(map(_KINDS.__getitem__, row))
            kinds = list(map(cache.get, code_list))
        return list(map(tuple, prox.tolist())), kinds

    def _beacons(self, keys: np.ndarray) -> tuple[list[Beacon], list[Beacon]]:
        """The P and NP beacons at each ``loc * 8 + heading`` key, cached."""
        if self._slot is None:
            return self._beacons_by_dict(keys.tolist())
        assert isinstance(self._beacon_p, np.ndarray) and isinstance(self._beacon_np, np.ndarray)
        slot = self._slot[keys]
        missing = slot < 0
        if missing.any():
            if self._n_beacons + keys.size > self.b.options.beacon_cache:
                # Evict everything: every key of this step is missing now, not only the ones
                # that were missing before (those would read a stale slot otherwise).
                self._slot.fill(-1)
                self._n_beacons = 0
                missing[:] = True
            new = np.unique(keys[missing]).tolist()
            n = self._n_beacons
            if n + len(new) > self._beacon_p.size:
                grow = max(2 * self._beacon_p.size, n + len(new))
                self._beacon_p = np.resize(self._beacon_p, grow)
                self._beacon_np = np.resize(self._beacon_np, grow)
            stop = n + len(new)
            pair_p, pair_np = self._beacon_pairs(new)
            for a, bp, bn in zip(range(n, stop), pair_p, pair_np, strict=True):
                self._beacon_p[a], self._beacon_np[a] = bp, bn  # one object per slot
            self._slot[new] = np.arange(n, stop, dtype=np.int32)
            self._n_beacons = n + len(new)
            slot = self._slot[keys]
        return self._beacon_p[slot].tolist(), self._beacon_np[slot].tolist()

    def _beacons_by_dict(self, keys: list[int]) -> tuple[list[Beacon], list[Beacon]]:
        cache_p, cache_np = self._beacon_p, self._beacon_np
        assert isinstance(cache_p, dict) and isinstance(cache_np, dict)  # no dense slot table
        if len(cache_p) > self.b.options.beacon_cache:
            cache_p.clear()
            cache_np.clear()
        sink_p = list(map(cache_p.get, keys))
        if None in sink_p:
            new = sorted({k for k, v in zip(keys, sink_p, strict=True) if v is None})
            pair_p, pair_np = self._beacon_pairs(new)
            cache_p.update(zip(new, pair_p, strict=True))
            cache_np.update(zip(new, pair_np, strict=True))
            sink_p = list(map(cache_p.get, keys))
        # every key is cached now: no None is left
        return cast("list[Beacon]", sink_p), cast("list[Beacon]", list(map(cache_np.get, keys)))

    def _beacon_pairs(self, keys: list[int]) -> tuple[list[Beacon], list[Beacon]]:
        """The P and the NP beacons at each flat cell and heading ``key = loc * 8 + h``.

        Scalar ``math`` over lists: after the first steps only a few robots a step stand on
        a (cell, heading) not seen before, too few to pay for numpy's call overheads.
        """
        t = self.b.tables
        loc, h = zip(*(divmod(k, N_DIR) for k in keys), strict=True)
        xs = [v // t.width - t.pad for v in loc]
        ys = [v % t.width - t.pad for v in loc]
        headings = [q * (math.pi / 4) for q in h]
        out = []
        for (lo_x, hi_x, lo_y, hi_y), (cx, cy) in zip(
            self._zones, self._centres.tolist(), strict=True
        ):
            dx = [cx - (x + 0.5) for x in xs]
            dy = [cy - (y + 0.5) for y in ys]
            bearing = map(wrap, map(sub, map(math.atan2, dy, dx), headings))
            at = [lo_x <= x <= hi_x and lo_y <= y <= hi_y for x, y in zip(xs, ys, strict=True)]
            fields = zip(bearing, map(math.hypot, dx, dy), at, strict=True)
            out.append(list(map(_new_tuple, repeat(Beacon), fields)))
        return out[0], out[1]

    def _messages(self) -> list[tuple[Message, ...]]:
        """Last step's broadcasts as every robot hears them now (``[]``: none were made).

        :func:`.mechanics.deliver` measures each from the cell centre its sender broadcast
        from to the receiver's cell centre and heading now.
        """
        sent = self.b.take_outbox()
        if not sent.senders.size:
            return []
        b = self.b
        c = b.centres()
        return deliver(
            sent, c[:, 0], c[:, 1], b._h * (math.pi / 4), b.engine.sensors.comm_radius, b.disabled
        )


class SwarmSensing:
    """Every robot's senses as arrays (``swarm.Senses``), for the swarm path.

    The same compiled passes as :class:`PerceptionBuilder` over all robots, the camera's
    detections read from numeric copies of the Detection table, and the beacons computed
    in compiled code with the builder's own operations (``grid_kernels.swarm_rows``), so
    each value has the bits the Perception's would.
    """

    def __init__(self, backend: GridBackend):
        self.b = backend
        t = backend.tables
        dets = t.detections.tolist()
        self._det_kind = np.array([int(d.kind) for d in dets], dtype=np.int64)
        self._det_bearing = np.array([d.bearing for d in dets], dtype=np.float64)
        self._det_distance = np.array([d.distance for d in dets], dtype=np.float64)
        self._heading = np.array(_HEADING)
        self._bearings = np.array(PROXIMITY_BEARINGS)
        self._sink_centres = np.array([backend.world.sink(k).centre for k in (Kind.P, Kind.NP)])
        self._sink_zones = np.array(
            [backend.sink_zone(k) for k in (Kind.P, Kind.NP)], dtype=np.int64
        )

    def senses(self) -> Any:
        """This step's :class:`~epuck_swarm.swarm.Senses` (last step's broadcasts heard)."""
        from ..swarm import Senses

        b = self.b
        t = b.tables
        loc, h = b._loc, b._h
        n = loc.size
        start, m_bearing, m_distance, m_payload = self._messages(n)
        steps, hit, first = b.scan_all()
        prox, kind_j, _, lcode, codes, counts = _scan_readings(b, loc, h, steps, hit, first)
        sigma = b.engine.sensors.proximity_noise
        if sigma > 0:
            prox = np.clip(prox + b._rng.normal(0.0, sigma, prox.shape), 0, 1)
        width = int(counts.max()) if n else 0
        cam_kind = np.zeros((n, width), dtype=np.int64)
        cam_bearing = np.zeros((n, width))
        cam_distance = np.zeros((n, width))
        beacons = np.empty((n, 2, 3))
        grid_kernels.swarm_rows(
            codes,
            counts,
            self._det_kind,
            self._det_bearing,
            self._det_distance,
            loc,
            h,
            t.width,
            t.pad,
            self._sink_centres,
            self._sink_zones,
            cam_kind,
            cam_bearing,
            cam_distance,
            beacons,
        )
        loadable = np.stack([(lcode & 1) != 0, (lcode & 2) != 0], axis=1)
        pos = (t.cells(loc) - b._start).astype(float)
        return Senses(
            proximity=prox,
            proximity_kinds=kind_j,
            proximity_raw=prox,
            bearings=self._bearings,
            cam_kind=cam_kind,
            cam_bearing=cam_bearing,
            cam_distance=cam_distance,
            cam_count=counts,
            loadable=loadable,
            beacons=beacons,
            carrying=b._carry.astype(np.int64),
            position=pos,
            heading=self._heading[h],
            msg_start=start,
            msg_bearing=m_bearing,
            msg_distance=m_distance,
            msg_payload=m_payload,
            alive=~b.disabled,
        )

    def _messages(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        sent = self.b.take_outbox()
        if not sent.senders.size:
            return np.zeros(n + 1, dtype=np.int64), np.zeros(0), np.zeros(0), np.zeros((0, 0))
        b = self.b
        c = b.centres()
        return deliver_arrays(
            sent, c[:, 0], c[:, 1], b._h * (math.pi / 4), b.engine.sensors.comm_radius, b.disabled
        )
