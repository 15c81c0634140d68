"""Converting a sweep directory of one Parquet part per run into the batched results store.

Sweeps before the store wrote ``parts/<ab>/<run id>.parquet`` and ``errors/<ab>/<run
id>.parquet``, one file per run. :func:`convert` feeds every part through a
:class:`~epuck_swarm.store.ResultStore` (so the rows are split exactly as a sweep splits
them, the detail kept: the parts held it) and deletes the old folders once every row is in
the store. It is resumable: a killed conversion has written whole batches only, and running
it again skips the runs the store already holds.
"""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from .errors import ConfigError
from .results import is_legacy
from .store import ResultStore


@dataclass(frozen=True)
class Converted:
    """What a conversion did.

    Attributes:
        runs: finished runs moved into the store.
        errors: error rows moved into the store.
        skipped: parts whose run the store already held (an earlier, killed conversion).
        batches: batch files written.
    """

    runs: int
    errors: int
    skipped: int
    batches: int


def _rows(path: Path) -> list[dict]:
    frame = pd.read_parquet(path)
    return [{str(k): v for k, v in r.items()} for r in frame.to_dict("records")]


def convert(out: str | os.PathLike) -> Converted:
    """Move every per-run part of the sweep directory ``out`` into its results store.

    Raises:
        ConfigError: ``out`` holds no per-run parts.
    """
    out = Path(out)
    if not is_legacy(out):
        raise ConfigError("DIR", str(out), "a sweep directory with per-run parts under parts/")
    runs = errors = skipped = 0
    with ResultStore(out, detail=True) as store:
        for kind in ("parts", "errors"):
            for path in sorted((out / kind).glob("*/*.parquet")):
                if path.name.startswith("."):
                    continue
                if path.stem in store.ok or (kind == "errors" and path.stem in store.failed):
                    skipped += 1
                    continue
                for row in _rows(path):
                    row.setdefault("status", "ok" if kind == "parts" else "error")
                    store.add(row)
                    runs += kind == "parts"
                    errors += kind == "errors"
    for kind in ("parts", "errors"):
        shutil.rmtree(out / kind, ignore_errors=True)
    return Converted(runs, errors, skipped, store.batches_written)
