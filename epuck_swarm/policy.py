"""A small neural policy: observation vectors in, action vectors out, saved as data.

The evolved forager (``--algorithm evolved``) is one of these shared by every robot, and
the learning environments (:mod:`epuck_swarm.envs`) can step one over a swarm's stacked
observations. Its inputs are :class:`~epuck_swarm.observation.Encoding` vectors and its
outputs action vectors of one form (:data:`~epuck_swarm.observation.ACTION_FORMS`): a
fully connected network with tanh units, whose last layer's tanh values are scaled to the
action space (wheel speeds to the wheels' limit, a bearing to [-pi, pi], flags and speed
to [0, 1]).

A network file is data, never a pickle: ``NAME.npz`` holds the weight arrays (read with
``allow_pickle=False``) and ``NAME.json`` beside it the header (format, encoding, action
form, layer sizes, wheel limit, and where the weights came from), so a file from someone
else cannot run code.
"""

from __future__ import annotations

import io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import files
from .errors import ConfigError
from .observation import ACTION_FORMS, Encoding

#: The header's ``format`` value, and the version this code reads and writes.
FORMAT = "epuck-swarm network"
VERSION = 1


@dataclass(frozen=True)
class Network:
    """A tanh network from observation vectors to action vectors.

    Attributes:
        encoding: how its inputs are made from a Perception.
        form: the action form of its outputs (``wheels`` or ``heading``).
        hidden: the hidden layers' sizes (may be empty: a linear map and tanh).
        weights: ``(W, b)`` per layer, ``W`` of shape (outputs, inputs).
        max_wheel: the wheels' limit (rad/s) its ``wheels`` outputs are scaled to.
        info: where the weights came from (JSON values: the run that evolved them).
    """

    encoding: Encoding
    form: str
    hidden: tuple[int, ...]
    weights: tuple[tuple[np.ndarray, np.ndarray], ...]
    max_wheel: float = 2 * math.pi
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        if self.form not in ACTION_FORMS:
            raise ConfigError("network action", self.form, ", ".join(ACTION_FORMS))
        sizes = layer_sizes(self.encoding, self.form, self.hidden)
        got = [(w.shape, b.shape) for w, b in self.weights]
        want = [((o, i), (o,)) for i, o in zip(sizes, sizes[1:], strict=False)]
        if got != want:
            raise ConfigError("network weights", str(got), f"layers of shapes {want}")
        # the outputs' scale and offset: tanh in [-1, 1] onto the action space
        if self.form == "wheels":
            scale = [self.max_wheel, self.max_wheel, 0.5, 0.5, 0.5]
            offset = [0.0, 0.0, 0.5, 0.5, 0.5]
        else:
            scale = [math.pi, 0.5, 0.5, 0.5, 0.5, 0.5]
            offset = [0.0, 0.5, 0.5, 0.5, 0.5, 0.5]
        object.__setattr__(self, "_scale", np.array(scale))
        object.__setattr__(self, "_offset", np.array(offset))

    # --- genome ------------------------------------------------------------------------

    @classmethod
    def from_genome(
        cls,
        genome: np.ndarray,
        encoding: Encoding,
        form: str,
        hidden: tuple[int, ...],
        max_wheel: float,
        info: dict[str, Any] | None = None,
    ) -> Network:
        """The network whose weights, layer by layer (W row-major, then b), are ``genome``."""
        sizes = layer_sizes(encoding, form, hidden)
        genome = np.asarray(genome, dtype=np.float64)
        if genome.shape != (genome_size(encoding, form, hidden),):
            raise ConfigError(
                "genome", str(genome.shape), f"({genome_size(encoding, form, hidden)},)"
            )
        layers, at = [], 0
        for i, o in zip(sizes, sizes[1:], strict=False):
            w = genome[at : at + i * o].reshape(o, i)
            at += i * o
            b = genome[at : at + o]
            at += o
            layers.append((w.copy(), b.copy()))
        return cls(encoding, form, tuple(hidden), tuple(layers), max_wheel, dict(info or {}))

    def genome(self) -> np.ndarray:
        """The weights as one flat vector (:meth:`from_genome`'s order)."""
        return np.concatenate([np.concatenate([w.ravel(), b]) for w, b in self.weights])

    # --- acting --------------------------------------------------------------------------

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Action vectors for observation vectors: ``(n, inputs)`` -> ``(n, outputs)``.

        One vector (``(inputs,)``) gives one action vector.
        """
        h = np.asarray(obs, dtype=np.float64)
        for w, b in self.weights:
            h = np.tanh(h @ w.T + b)
        return h * self._scale + self._offset  # type: ignore[attr-defined]

    # --- files ---------------------------------------------------------------------------

    def header(self) -> dict[str, Any]:
        """The JSON header of the network's file."""
        return {
            "format": FORMAT,
            "version": VERSION,
            "encoding": self.encoding.as_dict(),
            "action": self.form,
            "hidden": list(self.hidden),
            "activation": "tanh",
            "max_wheel_speed": self.max_wheel,
            "info": self.info,
        }

    def save(self, path: str | Path) -> Path:
        """Write ``path`` (``.npz``, the arrays) and its ``.json`` header, each atomically.

        Returns:
            The ``.npz`` path.
        """
        npz = Path(path).with_suffix(".npz")
        arrays = {}
        for k, (w, b) in enumerate(self.weights):
            arrays[f"W{k}"], arrays[f"b{k}"] = w, b
        buffer = io.BytesIO()
        np.savez(buffer, **arrays)  # type: ignore[arg-type]  # numpy's stub: allow_pickle
        files.write_bytes(npz, buffer.getvalue())
        files.write_text(npz.with_suffix(".json"), json.dumps(self.header(), indent=2) + "\n")
        return npz

    @classmethod
    def load(cls, path: str | Path, field_name: str = "weights") -> Network:
        """Read a network written by :meth:`save` (``path`` names its ``.npz`` or ``.json``).

        Raises:
            ConfigError: naming ``field_name``, for a missing or malformed file.
        """
        base = Path(path)
        npz, head = base.with_suffix(".npz"), base.with_suffix(".json")
        if not npz.is_file() or not head.is_file():
            raise ConfigError(
                field_name, str(path), "a network file pair NAME.npz + NAME.json (evolve --out)"
            )
        try:
            header = json.loads(head.read_text(encoding="utf-8"))
            if header.get("format") != FORMAT or header.get("version") != VERSION:
                raise ValueError(f"not a {FORMAT} file of version {VERSION}")
            hidden = tuple(int(h) for h in header["hidden"])
            with np.load(npz, allow_pickle=False) as data:
                weights = tuple(
                    (np.array(data[f"W{k}"], dtype=np.float64), np.array(data[f"b{k}"]))
                    for k in range(len(hidden) + 1)
                )
            return cls(
                Encoding.from_dict(header["encoding"]),
                str(header["action"]),
                hidden,
                weights,
                float(header["max_wheel_speed"]),
                dict(header.get("info", {})),
            )
        except ConfigError:
            raise
        except (ValueError, KeyError, TypeError, OSError) as e:
            raise ConfigError(field_name, str(path), f"a readable network file ({e})") from None


def layer_sizes(encoding: Encoding, form: str, hidden: tuple[int, ...]) -> list[int]:
    """Input, hidden and output sizes of a network."""
    return [encoding.size, *hidden, len(ACTION_FORMS[form])]


def genome_size(encoding: Encoding, form: str, hidden: tuple[int, ...]) -> int:
    """How many weights (and biases) a network has."""
    sizes = layer_sizes(encoding, form, hidden)
    return sum(o * (i + 1) for i, o in zip(sizes, sizes[1:], strict=False))
