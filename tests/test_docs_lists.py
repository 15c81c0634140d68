"""Docs follow the catalogue: every list of controllers or distributions in README.md and
docs/*.md names all of them, but for the subsets listed here with the reason each is one."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from epuck_swarm import catalogue

REPO = Path(__file__).resolve().parents[1]
PAGES = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
KINDS = {"controllers": tuple(catalogue.CONTROLLERS), "distributions": tuple(catalogue.GENERATORS)}

#: Lists that name a part of the catalogue on purpose: (page, names) -> why.
SUBSETS = {
    ("README.md", ("naive", "desert_ant", "honey_bee")): (
        "the loop that drew docs/img/show_scenario_b_40.png: the source's three algorithms"
    ),
    ("docs/worlds.md", ("uniform", "gaussian", "vein")): (
        "the loop that drew three of the pictures; clustered's, at another p, follows it"
    ),
    ("docs/algorithms.md", ("gaussian", "vein", "clustered")): (
        "the three generators with a rejection loop (uniform has none)"
    ),
    (
        "docs/controllers.md",
        ("naive", "desert_ant", "honey_bee", "threshold", "threshold_learning", "braitenberg"),
    ): "the built-ins with a swarm program (evolved and webots have none)",
    ("docs/learning.md", ("naive", "desert_ant", "honey_bee")): (
        "the evolution's baselines: the source's three algorithms"
    ),
}


def _lists(text: str, names: tuple[str, ...]) -> list[tuple[str, ...]]:
    """The lists of ``names`` in ``text``: a|b choices, prose or array lists of three or more
    (commas, and, or; quotes and backticks; over line breaks), and shell ``for x in a b c``."""
    name = "|".join(re.escape(n) for n in sorted(names, key=len, reverse=True))
    word = rf"(?<![\w-])(?:{name})(?![\w-])"
    item = rf"[`'\"]?{word}[`'\"]?"
    found = []
    for m in re.finditer(rf"{word}(?:\|{word})+", text):  # choices, e.g. --algorithm a|b
        found.append(tuple(m.group(0).split("|")))
    prose = rf"{item}(?:\s*(?:,\s*(?:and\s+|or\s+)?|\s+and\s+|\s+or\s+)\s*{item}){{2,}}"
    shell = rf"\bfor\s+\w+\s+in\s+{word}(?:\s+{word}){{2,}}"
    for pattern in (prose, shell):
        for m in re.finditer(pattern, text):
            found.append(tuple(re.findall(word, m.group(0))))
    return found


def _all_lists() -> list[tuple[str, str, tuple[str, ...]]]:
    out = []
    for page in PAGES:
        text = page.read_text(encoding="utf-8")
        for kind, names in KINDS.items():
            for found in _lists(text, names):
                out.append((page.relative_to(REPO).as_posix(), kind, found))
    return out


@pytest.mark.parametrize(("page", "kind", "found"), _all_lists())
def test_every_list_in_the_docs_names_the_whole_catalogue(page, kind, found):
    if (page, found) in SUBSETS:
        return
    missing = [n for n in KINDS[kind] if n not in found]
    assert not missing, f"{page}: the list {' '.join(found)} leaves out {', '.join(missing)}"


def test_the_scanner_finds_the_lists_it_is_meant_to():
    names = KINDS["controllers"]
    text = (
        "`--algorithm naive|desert_ant` and a controller (`naive`, `desert_ant`,\n  `honey_bee`)"
        '; algorithm = ["naive", "honey_bee", "threshold"]; for a in naive desert_ant honey_bee; '
        "compare naive and honey_bee"
    )
    assert _lists(text, names) == [
        ("naive", "desert_ant"),
        ("naive", "desert_ant", "honey_bee"),
        ("naive", "honey_bee", "threshold"),
        ("naive", "desert_ant", "honey_bee"),
    ]
    assert ("README.md", "controllers", ("naive", "desert_ant", "honey_bee")) in _all_lists()


def test_every_subset_listed_here_is_still_in_its_page():
    present = {(page, found) for page, _, found in _all_lists()}
    assert set(SUBSETS) <= present
