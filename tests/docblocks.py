"""The Python code blocks of the project's Markdown pages, read as the docs test runs them.

A block is fenced ```` ```python ````. The line just above the fence may hold one marker:

- ``<!-- file: NAME.py -->``: the block is a file the page asks the reader to save; it is
  written to ``NAME.py`` in the working directory (the later blocks use it), not executed.
- ``<!-- not run: REASON -->``: the block cannot run here (it needs a cluster, say); the
  docs test lists it as skipped with the reason. Keep these rare.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: The pages whose Python blocks run: the README and every page under docs/.
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]

_MARKER = re.compile(r"<!--\s*(file|not run):\s*(.*?)\s*-->")


@dataclass(frozen=True)
class Block:
    """One Python code block of a page.

    Attributes:
        page: the Markdown file.
        line: the line of its opening fence (1-based).
        code: its text.
        file: the file name it is saved as (a ``file:`` marker), or None.
        not_run: why it is not run (a ``not run:`` marker), or None.
    """

    page: Path
    line: int
    code: str
    file: str | None = None
    not_run: str | None = None

    @property
    def where(self) -> str:
        """``docs/x.md:12``."""
        return f"{self.page.relative_to(ROOT)}:{self.line}"


def blocks(page: Path) -> list[Block]:
    """Every ```` ```python ```` block of ``page``, in order."""
    lines = page.read_text(encoding="utf-8").splitlines()
    out = []
    i = 0
    while i < len(lines):
        if lines[i].strip() == "```python":
            start = i
            j = i + 1
            while lines[j].strip() != "```":
                j += 1
            marker = _MARKER.search(lines[start - 1]) if start else None
            kind, value = (marker.group(1), marker.group(2)) if marker else (None, None)
            out.append(
                Block(
                    page,
                    start + 1,
                    "\n".join(lines[start + 1 : j]) + "\n",
                    file=value if kind == "file" else None,
                    not_run=value if kind == "not run" else None,
                )
            )
            i = j
        i += 1
    return out


def fenced(page: Path, language: str, first_line: str) -> str:
    """The text of the ```` ```language ```` block of ``page`` whose first line is given."""
    lines = page.read_text(encoding="utf-8").splitlines()
    for i, line in enumerate(lines[:-1]):
        if line.strip() == f"```{language}" and lines[i + 1].strip() == first_line:
            end = next(j for j in range(i + 1, len(lines)) if lines[j].strip() == "```")
            return "\n".join(lines[i + 1 : end]) + "\n"
    raise LookupError(f"{page.name} has no {language} block starting {first_line!r}")


def saved_file(page: Path, name: str) -> str:
    """The text of the block that ``page`` asks the reader to save as ``name``."""
    for b in blocks(page):
        if b.file == name:
            return b.code
    raise LookupError(f"{page.name} has no block marked <!-- file: {name} -->")
