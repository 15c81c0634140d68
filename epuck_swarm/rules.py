"""Task rules shared by both backends: item accounting, gripping and delivery.

Items are never lost or duplicated: in the world + carried + delivered = initial, per kind,
after every step (``ItemLedger.check``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .contract import ITEM_KINDS, Kind

#: The ledger's counts as a checkpoint saves them: one row each, a column per item kind.
LEDGER_ROWS = ("initial", "in_world", "carried", "delivered")


@dataclass
class ItemLedger:
    """Counts of items by kind and where they are.

    Attributes:
        initial: items of each kind at the start.
        in_world: items still on the lattice.
        carried: items held by robots.
        delivered: items offloaded at their own sink (the ones that count).
    """

    initial: dict[Kind, int]
    in_world: dict[Kind, int] = field(default_factory=dict)
    carried: dict[Kind, int] = field(default_factory=lambda: dict.fromkeys(ITEM_KINDS, 0))
    delivered: dict[Kind, int] = field(default_factory=lambda: dict.fromkeys(ITEM_KINDS, 0))

    def __post_init__(self):
        if not self.in_world:
            self.in_world = dict(self.initial)

    def counts(self) -> np.ndarray:
        """``(4, 2)`` every count, rows :data:`LEDGER_ROWS`, columns ``ITEM_KINDS``."""
        return np.array(
            [[getattr(self, row)[k] for k in ITEM_KINDS] for row in LEDGER_ROWS], dtype=np.int64
        )

    def set_counts(self, counts: np.ndarray) -> None:
        """Set every count from :meth:`counts` (a checkpoint's)."""
        for row, values in zip(LEDGER_ROWS, counts.tolist(), strict=True):
            setattr(self, row, dict(zip(ITEM_KINDS, values, strict=True)))

    def pick(self, kind: Kind) -> None:
        """A robot gripped an item of ``kind`` from the lattice."""
        self.in_world[kind] -= 1
        self.carried[kind] += 1

    def lose_carried(self, kind: Kind) -> None:
        """A robot carrying ``kind`` was destroyed; its item goes back to the lattice count."""
        self.carried[kind] -= 1
        self.in_world[kind] += 1

    def try_release(self, carried: Kind, sink_here: Kind | None) -> bool:
        """Offload ``carried`` at the sink the robot is at (``None``: at no sink).

        An item offloaded only counts at its own sink (algorithms.md §1), so the release is refused
        anywhere else and the robot keeps the item.
        """
        if carried == Kind.NOTHING or sink_here != carried:
            return False
        self.carried[carried] -= 1
        self.delivered[carried] += 1
        return True

    def efficiency(self, kind: Kind) -> float:
        """E_P or E_NP: delivered over initial (NaN when the world had none, algorithms.md §10)."""
        n = self.initial[kind]
        return self.delivered[kind] / n if n else float("nan")

    def check(self, world_counts: dict[Kind, int]) -> None:
        """Assert conservation against the backend's own lattice counts."""
        for k in ITEM_KINDS:
            total = self.in_world[k] + self.carried[k] + self.delivered[k]
            if total != self.initial[k] or world_counts[k] != self.in_world[k]:
                raise AssertionError(
                    f"item accounting broken for {k.name}: world {world_counts[k]} "
                    f"(ledger {self.in_world[k]}) + carried {self.carried[k]} + delivered "
                    f"{self.delivered[k]} != initial {self.initial[k]}"
                )
