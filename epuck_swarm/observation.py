"""A robot's Perception as a fixed-size vector of numbers, and such a vector as an Action.

The one mapping between the robot contract and the arrays that learners see: the learning
environments (:mod:`epuck_swarm.envs`) give it to their agents as observations, and the
evolved controller (``--algorithm evolved``) feeds the same vector to its network, so a
policy trained in the environment runs as a controller unchanged. It imports numpy only.

An observation is the robot's own senses, in blocks (:data:`BLOCKS`), each a flat run of
numbers of the vector, every angle given as its sine and cosine:

- ``proximity`` (8): the distance sensors, k in [0, 1] (``proximity="normalised"``) or
  their own units (``"raw"``: the e-puck's ADC counts, 0-4095, with ``sensors.model =
  epuck``; k with the source's linear sensors and on the grid).
- ``proximity_kinds`` (8 x 4): what each distance sensor sees, one-hot over P, NP, robot,
  wall (all zero: nothing).
- ``camera`` (slots x 6): the nearest ``camera_slots`` detections, nearest first; each is
  one-hot over P, NP, robot, then sin and cos of its bearing and its distance over
  ``camera_range``; an empty slot is all zero.
- ``items`` (2 x 4): the nearest P then the nearest NP item the camera sees, whatever lies
  nearer: seen (0 or 1), sin and cos of its bearing, its distance over ``camera_range``;
  all zero when none of that kind is in view. The ``camera`` slots hold the nearest objects
  of any kind, so a P item behind two NP items is in this block only.
- ``loadable`` (2): whether a P, an NP item is in the gripper's reach.
- ``sinks`` (2 x 4): the P then the NP sink beacon: sin, cos of the bearing, the distance
  squashed as d / (d + ``distance_scale``), at the sink (0 or 1).
- ``home`` (4): the beacon of the sink of the carried item, as in ``sinks``; all zero when
  the robot carries nothing (a reading of the two beacons and the gripper together).
- ``carrying`` (2): one-hot over P, NP (all zero: nothing).
- ``path_integration`` (5): the path-integration estimate as a home vector: sin and cos of
  the bearing to the start, its squashed distance, then sin and cos of the estimated
  compass heading.
- ``messages`` (slots x 4): the nearest ``message_slots`` broadcasts heard: 1, sin and cos
  of the sender's bearing and its distance over ``comm_radius``. Payloads are the senders'
  own types and are not encoded.

An action vector has one of two forms (:data:`ACTION_FORMS`):

- ``wheels``: left and right wheel speeds (rad/s, within the body's limit), grip P, grip
  NP, release (each on above :data:`ON`). Drives the body directly (``Action.wheels``):
  continuous backend only.
- ``heading``: a bearing from the heading (rad, in [-pi, pi]), a speed (fraction of
  cruise), avoid, grip P, grip NP, release (flags on above :data:`ON`): the form the
  built-in controllers use, which the grid can carry out too.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Annotated, Any

import numpy as np

from .contract import Action, Kind, Perception
from .errors import ConfigError
from .validation import above, between, check, one_of

#: The observation's blocks, in the order of the vector.
BLOCKS = (
    "proximity",
    "proximity_kinds",
    "camera",
    "items",
    "loadable",
    "sinks",
    "home",
    "carrying",
    "path_integration",
    "messages",
)
#: The action forms and the meaning of each element of their vectors.
ACTION_FORMS = {
    "wheels": ("left", "right", "grip_P", "grip_NP", "release"),
    "heading": ("bearing", "speed", "avoid", "grip_P", "grip_NP", "release"),
}
#: A flag element of an action (grip, release, avoid) is on above this value; the action
#: space gives flags the range [0, 1].
ON = 0.5
#: The Kind values one-hot encoded by the proximity-kind, camera and item blocks.
_SEEN = {Kind.P: 0, Kind.NP: 1, Kind.ROBOT: 2, Kind.WALL: 3}
#: The bound of a distance over its sensor's range (camera, messages): 1 by definition (a
#: detection or a sender lies within range), with room for the rounding at the range's edge.
_OVER_RANGE = 1.5
_CAMERA_WIDTH = 6
_ITEM_WIDTH = 4
_MESSAGE_WIDTH = 4
_BEACON_WIDTH = 4
_P, _NP, _NOTHING = Kind.P, Kind.NP, Kind.NOTHING
_new_tuple = tuple.__new__


@dataclass(frozen=True)
class Encoding:
    """How a Perception becomes an observation vector, with the scales it divides by.

    A frozen set of plain numbers, saved with an evolved controller's weights: a policy
    sees its observations on the scales it was trained on, whatever world it runs in.

    Attributes:
        blocks: the blocks of the vector, a subset of :data:`BLOCKS` in that order.
        proximity: ``normalised`` (k in [0, 1]) or ``raw`` (the sensors' own units).
        raw_full_scale: the largest raw reading (4095 ADC counts with the e-puck's
            infrared response; 1 with the linear sensors), the upper bound of the
            ``raw`` block.
        camera_slots: detections kept, nearest first.
        message_slots: broadcasts kept, nearest first.
        camera_range: the camera's range (cells): detection distances are divided by it.
        comm_radius: the broadcast radius (cells): message distances are divided by it.
        distance_scale: the length (cells) at which a beacon's or the home vector's
            squashed distance d / (d + scale) reads 0.5. 10 cells: the nest is about that
            far from the middle of the small worlds the evolved forager is trained on, and
            the squashed value stays informative out to a few times that.
    """

    blocks: tuple[str, ...] = BLOCKS
    proximity: Annotated[str, one_of("normalised", "raw")] = "normalised"
    raw_full_scale: Annotated[float, above(0)] = 1.0
    camera_slots: Annotated[int, between(0, 64)] = 4
    message_slots: Annotated[int, between(0, 64)] = 2
    camera_range: Annotated[float, above(0, unit="cells")] = 5.0
    comm_radius: Annotated[float, above(0, unit="cells")] = 5.0
    distance_scale: Annotated[float, above(0, unit="cells")] = 10.0

    def __post_init__(self):
        check(self, "observation")
        blocks = tuple(self.blocks)
        unknown = [b for b in blocks if b not in BLOCKS]
        if unknown or not blocks or len(set(blocks)) != len(blocks):
            raise ConfigError(
                "observation.blocks", ",".join(blocks), "distinct names among " + ", ".join(BLOCKS)
            )
        object.__setattr__(self, "blocks", tuple(b for b in BLOCKS if b in blocks))

    @classmethod
    def of(cls, engine: Any, **options: Any) -> Encoding:
        """The encoding of a run's senses: its camera range, broadcast radius, raw scale.

        Args:
            engine: the run's :class:`~epuck_swarm.config.Engine`.
            options: other fields (``blocks``, ``proximity``, ``camera_slots``, ...).
        """
        sens = engine.sensors
        full = 4095.0 if sens.response == "ir" else 1.0
        return cls(
            raw_full_scale=full,
            camera_range=sens.camera_range,
            comm_radius=sens.comm_radius,
            **options,
        )

    def as_dict(self) -> dict[str, Any]:
        """The fields as JSON values (:meth:`from_dict` reads them back)."""
        out = asdict(self)
        out["blocks"] = list(self.blocks)
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Encoding:
        """An encoding from :meth:`as_dict`'s output."""
        return cls(**{**data, "blocks": tuple(data.get("blocks", BLOCKS))})

    # --- layout ------------------------------------------------------------------------

    def shapes(self) -> dict[str, tuple[int, ...]]:
        """Each block's shape, in vector order (a block of several rows is row-major)."""
        every = {
            "proximity": (8,),
            "proximity_kinds": (8, len(_SEEN)),
            "camera": (self.camera_slots, _CAMERA_WIDTH),
            "items": (2, _ITEM_WIDTH),
            "loadable": (2,),
            "sinks": (2, _BEACON_WIDTH),
            "home": (_BEACON_WIDTH,),
            "carrying": (2,),
            "path_integration": (5,),
            "messages": (self.message_slots, _MESSAGE_WIDTH),
        }
        return {b: every[b] for b in self.blocks}

    def slices(self) -> dict[str, slice]:
        """Where each block lies in the vector."""
        out, start = {}, 0
        for name, shape in self.shapes().items():
            n = math.prod(shape)
            out[name] = slice(start, start + n)
            start += n
        return out

    @property
    def size(self) -> int:
        """The vector's length."""
        return sum(math.prod(s) for s in self.shapes().values())

    def bounds(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Each block's (low, high) arrays, float32, for observation spaces."""
        out = {}
        for name, shape in self.shapes().items():
            low = np.zeros(shape, dtype=np.float32)
            high = np.ones(shape, dtype=np.float32)
            if name == "proximity" and self.proximity == "raw":
                high[:] = self.raw_full_scale
            elif name == "camera" and shape[0]:
                low[:, 3:5] = -1.0
                high[:, 5] = _OVER_RANGE
            elif name == "items":
                low[:, 1:3] = -1.0
                high[:, 3] = _OVER_RANGE
            elif name == "sinks":
                low[:, 0:2] = -1.0
            elif name == "home":
                low[0:2] = -1.0
            elif name == "path_integration":
                low[[0, 1, 3, 4]] = -1.0
            elif name == "messages" and shape[0]:
                low[:, 1:3] = -1.0
                high[:, 3] = _OVER_RANGE
            out[name] = (low, high)
        return out

    # --- encoding ------------------------------------------------------------------------

    def encode(self, perceptions: Sequence[Perception | None]) -> np.ndarray:
        """``(n, size)`` float32 observations; a destroyed robot's (None) row is all zero."""
        rows = [self._row(p) if p is not None else None for p in perceptions]
        if None not in rows:  # the usual case: one conversion for the whole swarm
            return np.array(rows, dtype=np.float32).reshape(len(rows), self.size)
        out = np.zeros((len(rows), self.size), dtype=np.float32)
        for i, row in enumerate(rows):
            if row is not None:
                out[i] = row
        return out

    def encode_one(self, p: Perception) -> np.ndarray:
        """One robot's observation vector, float32 as :meth:`encode`'s rows.

        A controller's network then sees exactly the values a policy sees in the
        environment, so a policy acts the same in both.
        """
        return np.array(self._row(p), dtype=np.float32)

    def _row(self, p: Perception) -> list[float]:
        """The vector as a list of floats (one list per robot, one array per swarm)."""
        row: list[float] = []
        add = row.extend
        blocks = self.blocks
        if "proximity" in blocks:
            if self.proximity == "raw" and p.proximity_raw:
                add(p.proximity_raw)
            else:
                add(p.proximity)
        if "proximity_kinds" in blocks:
            for k in p.proximity_kinds:
                cell = [0.0, 0.0, 0.0, 0.0]
                j = _SEEN.get(k)
                if j is not None:
                    cell[j] = 1.0
                add(cell)
        if "camera" in blocks:
            scale = self.camera_range
            seen = p.camera[: self.camera_slots]
            for d in seen:
                cell = [0.0, 0.0, 0.0, math.sin(d.bearing), math.cos(d.bearing), d.distance / scale]
                j = _SEEN.get(d.kind)
                if j is not None and j < 3:
                    cell[j] = 1.0
                add(cell)
            add([0.0] * (_CAMERA_WIDTH * (self.camera_slots - len(seen))))
        if "items" in blocks:
            scale = self.camera_range
            for kind in (_P, _NP):
                near = p.nearest(kind)
                if near is None:
                    add((0.0, 0.0, 0.0, 0.0))
                else:
                    angle = near.bearing
                    add((1.0, math.sin(angle), math.cos(angle), near.distance / scale))
        if "loadable" in blocks:
            load = p.loadable
            add((1.0 if _P in load else 0.0, 1.0 if _NP in load else 0.0))
        ds = self.distance_scale
        if "sinks" in blocks:
            for b in (p.sink_p, p.sink_np):
                add(
                    (
                        math.sin(b.bearing),
                        math.cos(b.bearing),
                        b.distance / (b.distance + ds),
                        1.0 if b.at_sink else 0.0,
                    )
                )
        if "home" in blocks:
            if p.carrying == _NOTHING:
                add((0.0, 0.0, 0.0, 0.0))
            else:
                b = p.sink_p if p.carrying == _P else p.sink_np
                add(
                    (
                        math.sin(b.bearing),
                        math.cos(b.bearing),
                        b.distance / (b.distance + ds),
                        1.0 if b.at_sink else 0.0,
                    )
                )
        if "carrying" in blocks:
            add((1.0 if p.carrying == _P else 0.0, 1.0 if p.carrying == _NP else 0.0))
        if "path_integration" in blocks:
            x, y = p.position
            dist = math.hypot(x, y)
            home = math.atan2(-y, -x) - p.heading  # the start, from the estimated heading
            add(
                (
                    math.sin(home) if dist else 0.0,
                    math.cos(home) if dist else 0.0,
                    dist / (dist + ds),
                    math.sin(p.heading),
                    math.cos(p.heading),
                )
            )
        if "messages" in blocks:
            heard = sorted(p.messages, key=_distance)[: self.message_slots]
            scale = self.comm_radius
            for m in heard:
                add((1.0, math.sin(m.bearing), math.cos(m.bearing), m.distance / scale))
            add([0.0] * (_MESSAGE_WIDTH * (self.message_slots - len(heard))))
        return row


def _distance(m: Any) -> float:
    return float(m.distance)


# --- actions -----------------------------------------------------------------------------


def action_bounds(form: str, max_wheel: float) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) float32 of an action vector of ``form`` (:data:`ACTION_FORMS`).

    Args:
        form: ``wheels`` or ``heading``.
        max_wheel: the wheels' speed limit (rad/s): ``body.max_wheel_speed /
            body.wheel_radius``.
    """
    if form == "wheels":
        low = [-max_wheel, -max_wheel, 0.0, 0.0, 0.0]
        high = [max_wheel, max_wheel, 1.0, 1.0, 1.0]
    elif form == "heading":
        low = [-math.pi, 0.0, 0.0, 0.0, 0.0, 0.0]
        high = [math.pi, 1.0, 1.0, 1.0, 1.0, 1.0]
    else:
        raise ConfigError("action", form, ", ".join(ACTION_FORMS))
    return np.array(low, dtype=np.float32), np.array(high, dtype=np.float32)


def max_wheel_speed(engine: Any) -> float:
    """The wheels' speed limit (rad/s) of a run's body."""
    return float(engine.body.max_wheel_speed / engine.body.wheel_radius)


def _grip(gp: float, gnp: float) -> Kind:
    if gp > ON and gp >= gnp:
        return _P
    if gnp > ON:
        return _NP
    return _NOTHING


def decode(form: str, a: Sequence[float] | np.ndarray) -> Action:
    """The Action an action vector of ``form`` asks for.

    Values are taken as they come: the backend clips wheel speeds at the body's limit and
    speeds to [0, 1], so a vector outside the action space drives as its clipped self.
    """
    if form == "wheels":
        left, right, gp, gnp, release = (float(v) for v in a[:5])
        return _new_tuple(
            Action, (None, 1.0, True, _grip(gp, gnp), release > ON, None, None, (left, right))
        )
    bearing, speed, avoid, gp, gnp, release = (float(v) for v in a[:6])
    return _new_tuple(
        Action, (bearing, speed, avoid > ON, _grip(gp, gnp), release > ON, None, None, None)
    )


_GRIPS = (_NOTHING, _P, _NP)


def decode_many(form: str, a: np.ndarray) -> list[Action]:
    """:func:`decode` of every row of ``a`` (``(n, len(form))``), thresholds taken at once."""
    a = np.asarray(a, dtype=np.float64)
    gp, gnp = a[:, -3], a[:, -2]
    grip = np.where((gp > ON) & (gp >= gnp), 1, np.where(gnp > ON, 2, 0)).tolist()
    release = (a[:, -1] > ON).tolist()
    kinds = [_GRIPS[g] for g in grip]
    if form == "wheels":
        lr = a[:, :2].tolist()
        return [
            _new_tuple(Action, (None, 1.0, True, k, r, None, None, (w[0], w[1])))
            for k, r, w in zip(kinds, release, lr, strict=True)
        ]
    head = a[:, 0].tolist()
    speed = a[:, 1].tolist()
    avoid = (a[:, 2] > ON).tolist()
    return [
        _new_tuple(Action, (h, v, av, k, r, None, None, None))
        for h, v, av, k, r in zip(head, speed, avoid, kinds, release, strict=True)
    ]
