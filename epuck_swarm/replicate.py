"""Adaptive replication: each design cell runs until its means are as precise as asked.

A design's ``[replicate]`` table replaces the fixed ``runs``::

    [replicate]
    measure = "E_P"       # the result column whose mean must be precise
    halfwidth = 0.01      # or relative = 0.05 (of |mean|); exactly one of the two
    confidence = 0.95     # of the t interval of the mean
    min_runs = 5
    max_runs = 30

**The unit of the decision is the design cell**: the configurations that differ only in the
algorithm and its controller parameters (the report's variants), which table 7.1 compares
with each other. A cell's count n is the smallest n >= ``min_runs`` whose first n runs meet
the target for every configuration of the cell (the t interval of the mean of ``measure``
over its first n runs no wider than asked), or ``max_runs``; each of its configurations then
has exactly n runs in the analysis. A configuration on its own would stop on its own
variance, and two algorithms compared with different counts, each stopped when its own
sample looked tight, give the rank test of a win more false wins than the fixed design. The
cell's common count cuts that excess by more than half but does not remove it: about
5.4 % false wins against 5 % nominal on synthetic A/A pairs (measured: docs/sweeps.md,
"Adaptive replication").

The count is a function of the cell's own results: run i of a configuration is seeded by i,
as in every design, so 1 worker, 2 workers and Dask give the same rows. A run is started only
once the count needs it (the first ``min_runs`` of every configuration, then one more of each
while the cell misses its target), never ahead of the decision, so no run is surplus. Rows
beyond a cell's count that a directory holds anyway (from a fixed design swept into it) are
left out of the analysis and counted as surplus.

Values: the interval is over the finite values of the first n runs. A configuration whose
measure is undefined (NaN) in all of them meets any target (E_P when the world has no P
item, r = 0); one with a single finite value does not. A run that failed holds its cell at
that look until a later invocation runs it again.
"""

from __future__ import annotations

import dataclasses
import functools
import heapq
import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from .config import SHARED_SECTIONS
from .errors import ConfigError
from .validation import is_integer, is_number

if TYPE_CHECKING:  # design imports this module
    import pandas as pd

    from .design import Configuration, Design, Run

#: The result columns a ``[replicate]`` table may name: outcome measures every run records.
MEASURES = (
    "E_P",
    "E_NP",
    "delivered_P",
    "delivered_NP",
    "pickups_per_robot_step",
    "stuck_share",
    "round_trip_steps",
)
KEYS = ("measure", "halfwidth", "relative", "confidence", "min_runs", "max_runs")
#: The fewest runs of a t interval (its standard deviation needs two).
LEAST_RUNS = 2


@dataclass(frozen=True)
class Replicate:
    """A design's adaptive replication (its ``[replicate]`` table).

    Attributes:
        measure: the result column whose mean must be precise (one of :data:`MEASURES`).
        halfwidth: the widest allowed half-width of the interval, in the measure's units.
        relative: or the widest allowed half-width as a share of |mean| (exactly one of the
            two is set).
        confidence: the interval's confidence, in (0, 1).
        min_runs: runs every configuration gets before the first look.
        max_runs: runs a cell stops at whether or not it met the target.
    """

    measure: str = "E_P"
    halfwidth: float | None = None
    relative: float | None = None
    confidence: float = 0.95
    min_runs: int = 5
    max_runs: int = 30

    def target(self, mean: float) -> float:
        """The widest half-width allowed at this mean."""
        if self.halfwidth is not None:
            return self.halfwidth
        assert self.relative is not None
        return self.relative * abs(mean)

    @property
    def bound(self) -> float:
        """The target's number: the half-width, or the share of |mean|."""
        value = self.halfwidth if self.halfwidth is not None else self.relative
        assert value is not None
        return value

    def looser(self, bound: float) -> Replicate:
        """The same rule with another target number (of the same kind)."""
        if self.halfwidth is not None:
            return dataclasses.replace(self, halfwidth=bound)
        return dataclasses.replace(self, relative=bound)

    def describe(self) -> str:
        """The rule in one phrase, for reports and notes."""
        target = (
            f"±{self.halfwidth:g}"
            if self.halfwidth is not None
            else f"±{100 * self.bound:g} % of the mean"
        )
        return (
            f"{self.min_runs} to {self.max_runs} runs, until the {100 * self.confidence:g} % "
            f"t interval of the mean {self.measure} is at most {target}"
        )

    def as_table(self) -> dict[str, Any]:
        """The ``[replicate]`` table of the canonical design file."""
        out: dict[str, Any] = {"measure": self.measure}
        if self.halfwidth is not None:
            out["halfwidth"] = self.halfwidth
        else:
            out["relative"] = self.relative
        out.update(confidence=self.confidence, min_runs=self.min_runs, max_runs=self.max_runs)
        return out


def parse_replicate(table: object, where: str, runs: object = None) -> Replicate:
    """The ``[replicate]`` table, checked; one-line ConfigErrors naming the key.

    Args:
        table: the parsed TOML value.
        where: how to name the design in errors.
        runs: the design's top-level ``runs`` if it gives one: it must equal ``max_runs``
            (which defaults to it).
    """
    name = f"{where}: replicate"
    if not isinstance(table, dict):
        raise ConfigError(name, table, "a table [replicate]")
    for key in table:
        if key not in KEYS:
            raise ConfigError(f"{name}.{key}", table[key], "a key among " + ", ".join(KEYS))
    measure = table.get("measure", Replicate.measure)
    if measure not in MEASURES:
        raise ConfigError(f"{name}.measure", measure, ", ".join(MEASURES))
    given = [k for k in ("halfwidth", "relative") if k in table]
    if len(given) != 1:
        raise ConfigError(name, sorted(given) or "neither", "exactly one of halfwidth and relative")
    value = table[given[0]]
    if not (is_number(value) and math.isfinite(value) and value > 0):
        raise ConfigError(f"{name}.{given[0]}", value, "a number > 0")
    confidence = table.get("confidence", Replicate.confidence)
    if not (is_number(confidence) and 0 < confidence < 1):
        raise ConfigError(f"{name}.confidence", confidence, "a number in (0, 1), e.g. 0.95")
    min_runs = table.get("min_runs", Replicate.min_runs)
    if not (is_integer(min_runs) and min_runs >= LEAST_RUNS):
        raise ConfigError(f"{name}.min_runs", min_runs, f"an integer >= {LEAST_RUNS}")
    max_runs = table.get("max_runs", runs if runs is not None else Replicate.max_runs)
    if not (is_integer(max_runs) and max_runs >= min_runs):
        raise ConfigError(f"{name}.max_runs", max_runs, f"an integer >= min_runs ({min_runs})")
    if runs is not None and runs != max_runs:
        raise ConfigError(f"{where}: runs", runs, f"{max_runs} ([replicate] max_runs) or left out")
    return Replicate(
        measure=measure,
        confidence=float(confidence),
        min_runs=min_runs,
        max_runs=max_runs,
        **{given[0]: float(value)},
    )


# -- the rule -------------------------------------------------------------------------------


@functools.lru_cache(maxsize=4096)
def t_quantile(confidence: float, dof: int) -> float:
    """The two-sided t quantile of ``confidence`` with ``dof`` degrees of freedom."""
    from scipy.stats import t

    return float(t.ppf(0.5 + confidence / 2, dof))


@dataclass(frozen=True)
class Estimate:
    """The mean of a configuration's first n runs and its interval.

    Attributes:
        runs: n.
        finite: how many of them have a finite value.
        mean: the mean of the finite values (NaN if none).
        halfwidth: the t interval's half-width (0 with no finite value, inf with one).
    """

    runs: int
    finite: int
    mean: float
    halfwidth: float

    def meets(self, rule: Replicate) -> bool:
        """Whether this interval is as narrow as ``rule`` asks (always, with no value)."""
        if self.finite == 0:
            return True
        return self.halfwidth <= rule.target(self.mean)


def estimate(values: Sequence[float], confidence: float) -> Estimate:
    """The t interval of the mean of ``values`` (NaNs left out)."""
    xs = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    k = len(xs)
    if k == 0:
        return Estimate(len(values), 0, math.nan, 0.0)
    mean = math.fsum(xs) / k
    if k == 1:
        return Estimate(len(values), 1, mean, math.inf)
    var = math.fsum((x - mean) ** 2 for x in xs) / (k - 1)
    hw = t_quantile(confidence, k - 1) * math.sqrt(var / k)
    return Estimate(len(values), k, mean, hw)


@dataclass(frozen=True)
class Count:
    """Where a cell stands.

    Attributes:
        runs: the runs each configuration has in the analysis (decided), or needs before
            the next look (undecided).
        decided: whether the count is final.
        met: decided with every configuration meeting the target (False: stopped at
            ``max_runs``, or undecided).
    """

    runs: int
    decided: bool
    met: bool


def decide(columns: Sequence[Mapping[int, float]], rule: Replicate) -> Count:
    """The count of a cell from its configurations' values by run index.

    The smallest n >= ``min_runs`` whose first n runs of every configuration meet the
    target, or ``max_runs``; undecided (with the n of the next look) while a run below that
    n has no value yet. A function of the values alone, whatever order they came in.
    """
    n = rule.min_runs
    while True:
        if any(i not in col for col in columns for i in range(n)):
            return Count(n, decided=False, met=False)
        met = all(
            estimate([col[i] for i in range(n)], rule.confidence).meets(rule) for col in columns
        )
        if met or n >= rule.max_runs:
            return Count(n, decided=True, met=met)
        n += 1


def cell_key(config: Configuration) -> tuple[tuple[str, Any], ...]:
    """A configuration's design cell: its factors without the algorithm and its parameters."""
    return tuple((k, v) for k, v in config.values if not _variant_key(k))


def _variant_key(key: str) -> bool:
    if key == "algorithm":
        return True
    parts = key.split(".")
    return len(parts) == 3 and parts[0] == "param" and parts[1] not in SHARED_SECTIONS


def cells(configs: Sequence[Configuration]) -> list[list[Configuration]]:
    """The configurations grouped by cell, cells and members in the order given."""
    groups: dict[tuple, list[Configuration]] = {}
    for cfg in configs:
        groups.setdefault(cell_key(cfg), []).append(cfg)
    return list(groups.values())


# -- the sweep's plan -----------------------------------------------------------------------


@dataclass
class _Cell:
    configs: list[Configuration]
    cost: float
    values: list[dict[int, float]]
    makers: list[Callable[[int], Run]]
    count: Count = field(default_factory=lambda: Count(0, False, False))
    blocked: bool = False


class Plan:
    """The runs of an adaptive design, issued as the cells' counts need them.

    An iterator of :class:`~epuck_swarm.design.Run` for the sweep's executors that is told
    each row as it lands (:meth:`land`); it runs dry while every undecided cell waits for a
    run in flight, and has more once one lands, so the executors pull it again after each
    row (they do: the sweep records a row before the next pull). Costliest cells first, and
    a cell's next look before a cheaper cell's first runs, so no long cell is left alone at
    the end.

    Args:
        design: the design (with ``replicate``).
        finished: :func:`finished_values` of the sweep directory.
        cost: a configuration's relative cost (the sweep's ordering).
    """

    def __init__(self, design: Design, finished: Finished, cost: Any) -> None:
        assert design.replicate is not None
        self.design = design
        self.rule = design.replicate
        self._heap: list[tuple[float, int, Run]] = []
        self._queued: set[str] = set()
        self._seq = 0
        self._cells: list[_Cell] = []
        self._of: dict[Configuration, _Cell] = {}
        self._bound = self._needed = self._undecided = 0  # kept as the counts change
        configs = sorted(design.configurations(), key=cost, reverse=True)
        self.finished = 0
        for members in cells(configs):
            makers = [design.runs_from(c) for c in members]
            cell = _Cell(members, max(cost(c) for c in members), [{} for _ in members], makers)
            for j, cfg in enumerate(members):
                self._of[cfg] = cell
                for i, (run_id, value) in (
                    finished.get(cfg.config_id, {}).items() if finished else ()
                ):
                    # the same configuration under another base seed is another run
                    if i < self.rule.max_runs and makers[j](i).run_id == run_id:
                        cell.values[j][i] = value
            self._cells.append(cell)
            self._advance(cell)
            self.finished += sum(1 for col in cell.values for i in col if i < cell.count.runs)

    def __iter__(self) -> Iterator[Run]:
        return self

    def __next__(self) -> Run:
        if not self._heap:
            raise StopIteration
        return heapq.heappop(self._heap)[2]

    def land(self, run: Run, row: Mapping[str, Any]) -> None:
        """Record a run's row (ok or error) and queue what its cell needs next."""
        cell = self._of[run.config]
        self._queued.discard(run.run_id)
        if row.get("status") != "ok":
            cell.blocked = True  # retried by the next invocation, as every failed run
            return
        j = cell.configs.index(run.config)
        cell.values[j][run.index] = _value(row.get(self.rule.measure))
        self._advance(cell)

    def _totals(self, cell: _Cell, sign: int) -> None:
        k = len(cell.configs)
        if not cell.count.runs:  # not yet decided once
            return
        self._needed += sign * k * cell.count.runs
        self._bound += sign * k * (cell.count.runs if cell.count.decided else self.rule.max_runs)
        self._undecided += sign * (not cell.count.decided)

    def _advance(self, cell: _Cell) -> None:
        self._totals(cell, -1)
        cell.count = decide(cell.values, self.rule)
        self._totals(cell, +1)
        if cell.count.decided or cell.blocked:
            return
        for j, make in enumerate(cell.makers):
            for i in range(cell.count.runs):
                if i in cell.values[j]:
                    continue
                run = make(i)
                if run.run_id not in self._queued:
                    self._queued.add(run.run_id)
                    self._seq += 1
                    heapq.heappush(self._heap, (-cell.cost, self._seq, run))

    def bound(self) -> int:
        """The most runs the design can need in all: decided counts, else max_runs."""
        return self._bound

    def needed(self) -> int:
        """Runs the counts ask for so far: decided counts, and each undecided cell's look."""
        return self._needed

    def undecided(self) -> int:
        """Cells whose count is not final (a failed run holds them, or the sweep stopped)."""
        return self._undecided

    def n_cells(self) -> int:
        """Cells of the design."""
        return len(self._cells)


def _value(v: Any) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


#: Finished runs by configuration id and run index: (run id, the measure's value).
Finished = dict[str, dict[int, tuple[str, float]]]


def finished_values(out: Any, measure: str) -> Finished:
    """Every finished run in the sweep directory ``out`` with its ``measure``.

    Four columns of the summary table (the journal of a killed sweep is in it once the
    store has been opened).
    """
    from .results import read_results

    rows = read_results(out, columns=["run_id", "config_id", "run_index", measure])
    found: Finished = {}
    if not len(rows) or not {"run_id", "config_id", "run_index"} <= set(rows.columns):
        return found
    values = rows[measure] if measure in rows.columns else [math.nan] * len(rows)
    for run_id, cid, i, v in zip(
        rows["run_id"], rows["config_id"], rows["run_index"], values, strict=True
    ):
        found.setdefault(str(cid), {})[int(i)] = (str(run_id), _value(v))
    return found


# -- the analysis ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Selection:
    """The rows an adaptive design's analysis uses, and what each configuration got.

    Attributes:
        rows: the rows within their cell's count.
        table: one row per configuration: ``config_id``, its factors, ``runs`` (used),
            ``mean``, ``halfwidth`` (achieved), ``target``, ``status`` (``met``,
            ``max_runs`` or ``undecided``).
        surplus: rows beyond their cell's count, left out.
        cells: cells in the design.
        undecided: cells whose count is not final.
        rule: the design's rule.
        counts: each cell's count.
    """

    rows: pd.DataFrame
    table: pd.DataFrame
    surplus: int
    cells: int
    undecided: int
    rule: Replicate
    counts: tuple[Count, ...] = ()


def select(design: Design, rows: pd.DataFrame) -> Selection:
    """The rows of an adaptive design within each cell's count (``rows``: its result rows).

    An undecided cell keeps the rows below its next look, so a report mid-sweep uses every
    run that the count already needs.
    """
    import pandas as pd

    rule = design.replicate
    assert rule is not None
    index: dict[str, tuple[int, int]] = {}  # config id -> (cell, member)
    groups = cells(design.configurations())
    for c, members in enumerate(groups):
        for j, cfg in enumerate(members):
            index[cfg.config_id] = (c, j)
    values: list[list[dict[int, float]]] = [[{} for _ in m] for m in groups]
    ok = bool(len(rows)) and {"config_id", "run_index"} <= set(rows.columns)
    measure = rows[rule.measure] if ok and rule.measure in rows.columns else None
    if ok:
        for k, (cid, i) in enumerate(zip(rows["config_id"], rows["run_index"], strict=True)):
            where = index.get(str(cid))
            if where is not None:
                v = math.nan if measure is None else _value(measure.iloc[k])
                values[where[0]][where[1]][int(i)] = v
    counts = [decide(v, rule) for v in values]
    table = []
    for members, cols, count in zip(groups, values, counts, strict=True):
        for cfg, col in zip(members, cols, strict=True):
            est = estimate([col[i] for i in range(count.runs) if i in col], rule.confidence)
            status = "undecided" if not count.decided else ("met" if count.met else "max_runs")
            table.append(
                {
                    "config_id": cfg.config_id,
                    **cfg.as_dict(),
                    "runs": est.runs,
                    "mean": est.mean,
                    "halfwidth": est.halfwidth,
                    "target": rule.target(est.mean),
                    "status": status,
                }
            )
    if not ok:
        return Selection(rows, pd.DataFrame(table), 0, len(groups), len(groups), rule)
    limit = {
        cfg.config_id: count.runs
        for members, count in zip(groups, counts, strict=True)
        for cfg in members
    }
    keep = [
        int(i) < limit.get(str(cid), 0)
        for cid, i in zip(rows["config_id"], rows["run_index"], strict=True)
    ]
    kept = rows[keep].reset_index(drop=True)
    return Selection(
        kept,
        pd.DataFrame(table),
        surplus=len(rows) - len(kept),
        cells=len(groups),
        undecided=sum(not c.decided for c in counts),
        rule=rule,
        counts=tuple(counts),
    )
