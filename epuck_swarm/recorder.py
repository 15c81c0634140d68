"""The recorder: E_P^t, E_NP^t, tau(t) and the share of robots per state, every N steps."""

from __future__ import annotations

from collections import Counter
from typing import TYPE_CHECKING

from .contract import Kind

if TYPE_CHECKING:
    from .trial import Trial


class Recorder:
    """Samples the swarm at t = 0, every ``every`` steps, and at the last step.

    ``series`` maps a column to its list of samples: ``t``, ``E_P``, ``E_NP``, ``tau`` and one
    ``state:<name>`` share per controller state seen (0 where a state is empty).
    """

    def __init__(self, every: int = 200):
        self.every = every
        self.series: dict[str, list] = {"t": [], "E_P": [], "E_NP": [], "tau": []}
        self._last = -1

    def start(self, trial: Trial) -> None:
        """Take the t = 0 sample."""
        self._sample(trial)

    def after_step(self, trial: Trial) -> None:
        """Sample on the period."""
        if trial.t % self.every == 0:
            self._sample(trial)

    def finish(self, trial: Trial) -> None:
        """Take the final sample if the run did not end on the period."""
        if self._last != trial.t:
            self._sample(trial)

    def _sample(self, trial: Trial) -> None:
        led = trial.backend.ledger
        s = self.series
        n_before = len(s["t"])
        s["t"].append(trial.t)
        s["E_P"].append(led.efficiency(Kind.P))
        s["E_NP"].append(led.efficiency(Kind.NP))
        s["tau"].append(trial.tau)
        n = len(trial.controllers)
        counts = Counter(c.state for c in trial.controllers)
        for state in counts:
            s.setdefault(f"state:{state}", [0.0] * n_before)
        for key in s:
            if key.startswith("state:"):
                s[key].append(counts.get(key[6:], 0) / n if n else 0.0)
        self._last = trial.t
