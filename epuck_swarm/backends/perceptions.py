"""A step's sensor readings as the Perceptions the controllers decide on.

This is the only per-robot Python of a continuous step: the contract's types are Python
tuples (``contract.py``), so each robot's snapshot is built from the compiled sensors'
arrays (``sensing.Readings``) with as few Python operations per robot as possible.
"""

from __future__ import annotations

from itertools import repeat

import numpy as np

from ..contract import Beacon, Detection, Kind, Message, Perception, new_perception
from .sensing import Readings

_KIND_OF = tuple(Kind)  # Kind by value without the Enum call (hot loop)
_new_tuple = tuple.__new__
_LOADABLE = {
    (False, False): frozenset(),
    (True, False): frozenset({Kind.P}),
    (False, True): frozenset({Kind.NP}),
    (True, True): frozenset({Kind.P, Kind.NP}),
}
#: The most distance-sensor patterns kept as ready Kind tuples before the cache starts over.
KIND_ROWS = 4096


class PerceptionBuilder:
    """Builds every robot's Perception of a step; remembers the distance-sensor patterns.

    What the 8 distance sensors see repeats from robot to robot and step to step, so each
    pattern's tuple of Kinds is built once.
    """

    def __init__(self) -> None:
        self._kind_rows: dict[tuple[int, ...], tuple[Kind, ...]] = {}

    def perceptions(
        self,
        r: Readings,
        proximity: np.ndarray,
        raw: np.ndarray | None,
        bearings: tuple[float, ...],
        messages: list[tuple[Message, ...]],
        carried: np.ndarray,
        pi: np.ndarray,
        senses: list | None = None,
    ) -> list[Perception | None]:
        """One Perception per robot.

        Args:
            r: the compiled sensors' readings.
            proximity: ``(n, 8)`` the distance-sensor readings k (noisy, if noise is on).
            raw: ``(n, 8)`` the readings in the sensors' own units, or None where they are
                k itself (the linear response).
            bearings: the distance sensors' bearings (rad from the heading).
            messages: each robot's broadcasts heard.
            carried: ``(n,)`` Kind value of each robot's carried item.
            pi: ``(n, 3)`` each robot's path-integration x, y and heading.
            senses: each robot's on-demand senses (``senses.RobotSenses``), or None.
        """
        kinds = _KIND_OF
        count = r.camera_count
        real = np.arange(r.camera_kind.shape[1])[None, :] < count[:, None]
        dets = [
            _new_tuple(Detection, (kinds[kd], b, d))
            for kd, b, d in zip(
                r.camera_kind[real].tolist(),
                r.camera_bearing[real].tolist(),
                r.camera_distance[real].tolist(),
                strict=True,
            )
        ]
        ends = np.cumsum(count).tolist()
        starts = [0, *ends[:-1]]
        cams = [tuple(dets[a:b]) for a, b in zip(starts, ends, strict=True)]
        patterns = self._kind_rows
        if len(patterns) > KIND_ROWS:
            patterns.clear()
        prox_kinds = [
            patterns.get(key) or patterns.setdefault(key, tuple([kinds[v] for v in key]))
            for key in map(tuple, r.proximity_kinds.tolist())
        ]
        loadable = [_LOADABLE[p, q] for p, q in r.grip.tolist()]
        beacons = [
            [_new_tuple(Beacon, (b, d, a == 1.0)) for b, d, a in sink]
            for sink in r.beacons.transpose(1, 0, 2).tolist()
        ]
        ks = list(map(tuple, proximity.tolist()))
        raws = ks if raw is None else list(map(tuple, raw.tolist()))
        return [
            new_perception(
                prox, pk, cam, load, bp, bnp, kinds[c], (p[0], p[1]), p[2], m, rw, bearings, sn
            )
            for prox, pk, cam, load, bp, bnp, c, p, m, rw, sn in zip(
                ks,
                prox_kinds,
                cams,
                loadable,
                beacons[0],
                beacons[1],
                carried.tolist(),
                pi.tolist(),
                messages,
                raws,
                senses if senses is not None else repeat(None, len(ks)),
                strict=True,
            )
        ]
