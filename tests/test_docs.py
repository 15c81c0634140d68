"""Every Python code block of README.md and docs/*.md runs, so that no example can rot.

Each page's blocks run in order in one namespace (a later block may use what an earlier one
made), in a fresh working directory that holds the repository's ``worlds/``, ``designs/``
and ``examples/``, so that the paths a page writes are the paths a reader in a checkout
types. A block marked ``<!-- file: NAME.py -->`` is saved as that file instead; one marked
``<!-- not run: REASON -->`` is skipped with its reason (:mod:`tests.docblocks`).
"""

from __future__ import annotations

import os
import sys
import types

import pytest

from epuck_swarm import registry
from tests.docblocks import PAGES, ROOT, blocks

#: The most blocks the docs may leave unrun: they are for what truly cannot run here.
MOST_NOT_RUN = 3
#: The repository folders a page's relative paths may name.
LINKED = ("worlds", "designs", "examples", "docs")

RUNNABLE = [p for p in PAGES if any(b.not_run is None for b in blocks(p))]


def test_the_not_run_blocks_are_few_and_say_why():
    skipped = [b for p in PAGES for b in blocks(p) if b.not_run is not None]
    assert len(skipped) <= MOST_NOT_RUN, [b.where for b in skipped]
    assert all(b.not_run for b in skipped)


def test_every_page_with_python_is_run():
    with_python = {p for p in PAGES if blocks(p)}
    assert with_python <= set(RUNNABLE) | {
        p for p in with_python if all(b.not_run for b in blocks(p))
    }


@pytest.fixture
def reader_folder(tmp_path, monkeypatch):
    """A working directory as a reader's checkout looks, whose writes stay in tmp_path."""
    for name in LINKED:
        (tmp_path / name).symlink_to(ROOT / name, target_is_directory=True)
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))  # a saved module imports as the reader's does
    before = set(registry.names())
    modules = set(sys.modules)
    yield tmp_path
    for name in set(registry.names()) - before:
        registry.unregister(name)
    for name in set(sys.modules) - modules:
        if getattr(sys.modules[name], "__file__", "") and str(tmp_path) in str(
            sys.modules[name].__file__
        ):
            del sys.modules[name]


@pytest.mark.slow
@pytest.mark.parametrize("page", RUNNABLE, ids=lambda p: str(p.relative_to(ROOT)))
def test_the_python_blocks_of_a_page_run(page, reader_folder, monkeypatch):
    module = types.ModuleType("__docs__")  # as a notebook's __main__: a module in sys.modules
    monkeypatch.setitem(sys.modules, module.__name__, module)
    namespace = module.__dict__
    for block in blocks(page):
        if block.not_run is not None:
            continue
        if block.file is not None:
            (reader_folder / block.file).write_text(block.code, encoding="utf-8")
            continue
        try:
            exec(compile(block.code, block.where, "exec"), namespace)
        except Exception as e:
            e.add_note(f"in the Python block at {block.where} (cwd {os.getcwd()})")
            raise
