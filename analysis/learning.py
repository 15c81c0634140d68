"""The evolved forager against the source's algorithms: finals and rank tests per world.

``python -m epuck_swarm.analysis.learning DIR...`` reads sweep directories (the designs
``designs/learning_training.toml`` and ``designs/learning_b.toml``, docs/learning.md) and
prints, per world, each algorithm's final E_P and E_NP (mean ± standard error), its wins and
losses on each (the project's pairwise rank-sum tests, :mod:`epuck_swarm.analysis.wins`,
algorithms.md §7), and the evolved forager's outcome against each rival with the effect size
A12 (the share of pairs of runs the evolved forager wins), as Markdown.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

import pandas as pd

from epuck_swarm.errors import ConfigError
from epuck_swarm.results import read_results

from .frame import mean_se, tidy
from .wins import wins_losses

#: The learned controller's name (``--algorithm evolved``).
LEARNED = "evolved"
MEASURES = ("E_P", "E_NP")


def world_label(df: pd.DataFrame) -> str:
    """A world's factors in the project's symbols."""
    r = df.iloc[0]
    return (
        f"{r['distribution']} Λ={r['size']} p={r['density']:g} r={r['ratio']:g} "
        f"τ(0)={r['tau']:g} c={r['swarm_density']:g}, {r['backend']}, {r['steps']} steps"
    )


def comparison(df: pd.DataFrame) -> pd.DataFrame:
    """One row per algorithm: finals, wins and losses on E_P and E_NP, and vs the learned."""
    rows = []
    tests = {m: wins_losses(df, measure=m) for m in MEASURES}
    for key, sub in df.groupby("variant", sort=False):
        variant = str(key)
        row: dict[str, object] = {"algorithm": variant, "runs": len(sub)}
        for m in MEASURES:
            row[m] = mean_se(sub[m])
        for m in MEASURES:
            counts = {str(r["variant"]): r for r in tests[m].table.to_dict("records")}
            mine = counts[variant]
            row[f"{m} wins/losses"] = f"{int(mine['wins'])}/{int(mine['losses'])}"
        for m in MEASURES:
            pairs = tests[m].pairs
            row[f"evolved vs it, {m}"] = _versus(pairs, variant)
        rows.append(row)
    order = {"naive": 0, "desert_ant": 1, "honey_bee": 2, LEARNED: 3}
    out = pd.DataFrame(rows)
    return out.sort_values("algorithm", key=lambda s: s.map(order).fillna(9)).reset_index(drop=True)


def _versus(pairs: pd.DataFrame, rival: str) -> str:
    """The learned forager's outcome against ``rival``: win, loss or no decision, and A12."""
    if rival == LEARNED or pairs.empty:
        return ""
    hit = pairs[
        ((pairs["A"] == LEARNED) & (pairs["B"] == rival))
        | ((pairs["A"] == rival) & (pairs["B"] == LEARNED))
    ]
    if hit.empty:
        return "n/a"
    r = hit.iloc[0]
    mine = r["A"] == LEARNED
    outcome = int(r["outcome"]) * (1 if mine else -1)
    a12 = r["A12"] if mine else 1.0 - r["A12"]
    word = {1: "wins", -1: "loses", 0: "no decision"}[outcome]
    return f"{word} (p = {r['p']:.2g}, A12 = {a12:.2f})"


def markdown(table: pd.DataFrame) -> str:
    """A Markdown table."""
    cols = list(table.columns)
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for _, r in table.iterrows():
        lines.append("| " + " | ".join(str(r[c]) for c in cols) + " |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Print the comparison of every sweep directory given."""
    p = argparse.ArgumentParser(
        prog="python -m epuck_swarm.analysis.learning",
        description="The evolved forager vs the other algorithms in sweep directories: "
        "finals, wins and losses (rank-sum tests), and its outcome against each.",
    )
    p.add_argument("dirs", nargs="+", help="sweep directories")
    a = p.parse_args(argv)
    try:
        for d in a.dirs:
            df = tidy(read_results(d))
            if df.empty:
                raise ConfigError("DIR", d, "a sweep directory with results")
            print(f"### {world_label(df)}\n")
            print(markdown(comparison(df)) + "\n")
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
