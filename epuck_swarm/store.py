"""The results directory of a sweep: summary rows in batches, configurations once, detail apart.

A sweep of millions of runs cannot keep one file per run (the full design would be 3.6
million files and, at 231 kB a part, 830 GB). So the parent process, the only writer,
buffers finished rows and writes them as one Parquet file per batch into four tables under
``<out>/results/``::

    summary/part-<generation>.parquet  one row per finished run: scalars, time series,
                                       factors, ``config_id`` and ``config_hash``
    configs/part-<generation>.parquet  one row per resolved configuration (``config_hash``,
                                       ``config_id``, ``config_json``, ``cfg.*``)
    detail/part-<generation>.parquet   per-run detail, only with ``--detail``: the stuck map
                                       and the pickup events (:data:`DETAIL_COLUMNS`)
    errors/part-<generation>.parquet   one row per run that raised (message, traceback)
    journal-<generation>.jsonl         the rows of the batch being filled, one JSON line each

Crash safety. Every finished row is appended to the journal of the open generation before
it counts as done (flushed to the operating system at once, so a killed sweep loses none;
fsynced when a row arrives at least :data:`JOURNAL_SYNC_SECONDS` after the last fsync, and
whenever a batch is written, so a power cut can lose the rows recorded since the last fsync,
which then run again). A batch is written table by table, each file atomically (temporary file,
fsync, rename), summary last, and only then is its journal deleted. On opening, a journal
left by a killed sweep is written out as its own generation's files (replacing any of them
the kill left), so a crash at any point neither loses a finished run nor writes one twice:
the files of a generation come from exactly one journal. The ledger of finished runs is the
run ids of the summary table (one column read), of the journal being filled, and of this
invocation.

A failed run's error row is kept until the run succeeds: readers ignore the error rows of
runs that have a summary row, and keep the last one of a run that failed more than once.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import IO, Any

import pyarrow as pa
import pyarrow.parquet as pq

from . import files

#: The folder of a sweep directory that holds the results store.
RESULTS = "results"
#: The tables of the store (each a folder of Parquet files, one per batch).
TABLES = ("summary", "configs", "detail", "errors")
#: Rows per batch file: 1,823 files for the 3.6 million runs of designs/full.toml, each
#: about 7 MB at the 3.3 kB a row of a 10,000-step run, little to rewrite after a crash. The
#: journal and the batches cost the parent about 0.4 ms a row (docs/sweeps.md).
BATCH_ROWS = 2000
#: A batch is also written when its first row is this old (checked as rows arrive), so
#: that a slow sweep's finished rows reach the dataset within about half a minute.
BATCH_SECONDS = 30.0
#: Seconds between fsyncs of the journal (each row is flushed to the OS as it lands).
JOURNAL_SYNC_SECONDS = 1.0
#: Per-run detail that a design-level analysis does not read: the stuck map (92 kB of a
#: 231 kB part at Lambda = 500, 10,000 steps). Written only with ``--detail``.
DETAIL_COLUMNS = ("stuck_cells", "stuck_counts")
#: Prefix of the per-run event lists (about 30 kB a run at Lambda = 500): detail too.
DETAIL_PREFIX = "series.pickup_"
#: Keys of the resolved configuration that differ from run to run of one configuration
#: (the generated world's seed and layout, the injected faults): their ``cfg.*`` columns
#: (``cfg.world_meta.seed``, ``cfg.fault_log.destroyed_count``) stay in the summary row, and
#: the configs table's ``config_json`` leaves them out.
RUN_KEYS = ("world_meta", "fault_log")
#: Columns of a result row that belong to its configuration.
CONFIG_PREFIX = "cfg."
CONFIG_JSON = "config_json"
#: Compression of every table: zstd is about 10 % smaller than snappy on these rows.
COMPRESSION = "zstd"

_PART = re.compile(r"^part-(\d{8})\.parquet$")
_JOURNAL = re.compile(r"^journal-(\d{8})\.jsonl$")


def root(out: str | os.PathLike) -> Path:
    """The results store of the sweep directory ``out``."""
    return Path(out) / RESULTS


def table_files(out: str | os.PathLike, table: str) -> list[Path]:
    """The batch files of one table, in generation order."""
    folder = root(out) / table
    if not folder.is_dir():
        return []
    return sorted(p for p in folder.iterdir() if _PART.match(p.name))


def is_config_column(name: str) -> bool:
    """Whether a result column is stored once per configuration (``cfg.*``, ``config_json``)."""
    if name == CONFIG_JSON:
        return True
    if not name.startswith(CONFIG_PREFIX):
        return False
    top = name[len(CONFIG_PREFIX) :].split(".", 1)[0]
    return top not in RUN_KEYS


def is_detail_column(name: str) -> bool:
    """Whether a result column is per-run detail (written only with ``--detail``)."""
    return name in DETAIL_COLUMNS or name.startswith(DETAIL_PREFIX)


def config_hash(row: dict[str, Any]) -> str:
    """A short content hash of a row's resolved configuration (its configuration-level part).

    The design's ``config_id`` names the factors; the resolved configuration also depends on
    the code's defaults, so the configs table is keyed by this hash, and a configuration
    resolved differently by a newer version is a new row, not a silent mismatch.
    """
    items = sorted((k, v) for k, v in row.items() if is_config_column(k) and k != CONFIG_JSON)
    return hashlib.sha256(repr(items).encode()).hexdigest()[:12]


def split_row(
    row: dict[str, Any],
) -> tuple[dict[str, Any], dict[str, Any], Callable[[], dict[str, Any]]]:
    """A finished run's row as (summary, detail, configuration) rows.

    The configuration row is returned as a function, so that its JSON is rebuilt only for a
    configuration the store has not seen yet.
    """
    summary: dict[str, Any] = {}
    detail: dict[str, Any] = {"run_id": row.get("run_id")}
    for k, v in row.items():
        if is_config_column(k):
            continue
        if is_detail_column(k):
            detail[k] = v
        else:
            summary[k] = v
    key = config_hash(row)
    summary["config_hash"] = key

    def config() -> dict[str, Any]:
        cfg_json = row.get(CONFIG_JSON)
        full = json.loads(cfg_json) if isinstance(cfg_json, str) else {}
        shared = {k: v for k, v in full.items() if k not in RUN_KEYS}
        out = {
            "config_hash": key,
            "config_id": row.get("config_id"),
            CONFIG_JSON: json.dumps(shared, sort_keys=True, default=str),
        }
        out.update((k, v) for k, v in row.items() if is_config_column(k) and k != CONFIG_JSON)
        return out

    return summary, detail, config


def to_table(rows: list[dict[str, Any]]) -> pa.Table:
    """Rows (dicts with possibly different keys) as one Arrow table, keys in first-seen order.

    A column whose values Arrow cannot put in one type (a factor with strings and numbers)
    is stored as the values' JSON text.
    """
    keys = list(dict.fromkeys(k for r in rows for k in r))
    arrays = {}
    for k in keys:
        values = [r.get(k) for r in rows]
        try:
            arrays[k] = pa.array(values)
        except (pa.ArrowInvalid, pa.ArrowTypeError):
            arrays[k] = pa.array([None if v is None else json.dumps(v) for v in values])
    return pa.table(arrays)


def write_table(path: Path, table: pa.Table) -> Path:
    """Write ``table`` to ``path`` atomically, compressed."""
    return files.write_with(path, lambda f: pq.write_table(table, f, compression=COMPRESSION))


def read_ids(paths: Iterable[Path], column: str = "run_id") -> set[str]:
    """The values of one string column across Parquet files."""
    out: set[str] = set()
    for p in paths:
        if column in pq.read_schema(p).names:
            out.update(v for v in pq.read_table(p, columns=[column])[column].to_pylist() if v)
    return out


class ResultStore:
    """The writer of a sweep directory's results: batches, journal and the finished-run ledger.

    Use as a context manager (``with ResultStore(out) as store: store.add(row)``): opening
    recovers a killed sweep's journal and reads the ledger; closing writes the last batch.

    Args:
        out: the sweep directory.
        detail: write each run's detail (:data:`DETAIL_COLUMNS`) into ``detail/``.
        batch_rows: rows per batch file.
        batch_seconds: write a batch when its first row is this old.
        clock: the time source of ``batch_seconds`` (monotonic seconds).
    """

    def __init__(
        self,
        out: str | os.PathLike,
        *,
        detail: bool = False,
        batch_rows: int = BATCH_ROWS,
        batch_seconds: float = BATCH_SECONDS,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.out = Path(out)
        self.root = root(out)
        self.detail = detail
        self.batch_rows = batch_rows
        self.batch_seconds = batch_seconds
        self.clock = clock
        self.ok: set[str] = set()
        self.failed: set[str] = set()
        self.configs: set[str] = set()
        self.batches_written = 0
        self.seconds_writing = 0.0
        self._rows: list[dict[str, Any]] = []
        self._generation = 0
        self._journal: IO[str] | None = None
        self._synced = 0.0
        self._started = 0.0

    # -- opening and closing ----------------------------------------------------------------

    def __enter__(self) -> ResultStore:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def open(self) -> None:
        """Recover any journal a killed sweep left, then read the ledger."""
        self.root.mkdir(parents=True, exist_ok=True)
        for tmp in self.root.glob(f"*/.*{files.TMP_SUFFIX}"):  # left by a kill mid-write
            tmp.unlink(missing_ok=True)
        journals = {
            int(m.group(1)): p
            for p in self.root.glob("journal-*.jsonl")
            if (m := _JOURNAL.match(p.name))
        }
        gens = [_generation(p) for t in TABLES for p in table_files(self.out, t)]
        # A journal's generation is rewritten whole, so its own configs do not count as known.
        self.configs = read_ids(
            [p for p in table_files(self.out, "configs") if _generation(p) not in journals],
            "config_hash",
        )
        for gen, path in sorted(journals.items()):
            detail, rows = read_journal(path)
            if rows:
                self._write_batch(gen, rows, detail)
            path.unlink()
        self._generation = max([*gens, *journals], default=0) + 1
        self.ok = read_ids(table_files(self.out, "summary"))
        self.failed = read_ids(table_files(self.out, "errors")) - self.ok

    def close(self) -> None:
        """Write the buffered rows as the last batch."""
        self.flush()

    # -- rows -------------------------------------------------------------------------------

    def add(self, row: dict[str, Any]) -> bool:
        """Record a finished run's row (ok or error); True if it finished ok.

        The row is in the journal when this returns, so the run counts as done from then on;
        a full or old enough batch is written to the tables.
        """
        if self._journal is None:
            self._open_journal()
        assert self._journal is not None
        self._journal.write(json.dumps(row, default=_plain) + "\n")
        self._journal.flush()
        now = self.clock()
        if now - self._synced >= JOURNAL_SYNC_SECONDS:
            os.fsync(self._journal.fileno())
            self._synced = now
        self._rows.append(row)
        run_id = str(row.get("run_id"))
        ok = row.get("status") == "ok"
        if ok:
            self.ok.add(run_id)
            self.failed.discard(run_id)
        elif run_id not in self.ok:
            self.failed.add(run_id)
        if len(self._rows) >= self.batch_rows or now - self._started >= self.batch_seconds:
            self.flush()
        return ok

    def flush(self) -> None:
        """Write the buffered rows as one batch, then delete their journal."""
        if self._journal is None:
            return
        t0 = time.perf_counter()
        self._journal.flush()
        os.fsync(self._journal.fileno())
        self._journal.close()
        self._journal = None
        if self._rows:
            self._write_batch(self._generation, self._rows, self.detail)
        self._journal_path(self._generation).unlink(missing_ok=True)
        self._generation += 1
        self._rows = []
        self.seconds_writing += time.perf_counter() - t0

    def _journal_path(self, gen: int) -> Path:
        return self.root / f"journal-{gen:08d}.jsonl"

    def _open_journal(self) -> None:
        path = self._journal_path(self._generation)
        self._journal = open(path, "w", encoding="utf-8")  # noqa: SIM115  (kept open)
        self._journal.write(json.dumps({"journal": 1, "detail": self.detail}) + "\n")
        self._started = self._synced = self.clock()

    def _write_batch(self, gen: int, rows: list[dict[str, Any]], detail: bool) -> None:
        """Write one generation's files, summary last (the files of ``gen`` are replaced)."""
        summary, details, configs, errors = [], [], [], []
        for row in rows:
            if row.get("status") != "ok":
                errors.append(row)
                continue
            s, d, config = split_row(row)
            summary.append(s)
            if detail and len(d) > 1:
                details.append(d)
            if s["config_hash"] not in self.configs:
                self.configs.add(s["config_hash"])
                configs.append(config())
        name = f"part-{gen:08d}.parquet"
        for table, batch in (
            ("errors", errors),
            ("detail", details),
            ("configs", configs),
            ("summary", summary),
        ):
            if batch:
                write_table(self.root / table / name, to_table(batch))
            else:  # a killed sweep's file of this generation, if any, held no other rows
                (self.root / table / name).unlink(missing_ok=True)
        self.batches_written += 1


def _generation(path: Path) -> int:
    m = _PART.match(path.name)
    return int(m.group(1)) if m else 0


def read_journal(path: Path) -> tuple[bool, list[dict[str, Any]]]:
    """A journal's detail flag and rows; a torn last line (a kill mid-write) is dropped."""
    detail, rows = False, []
    with open(path, encoding="utf-8") as f:
        for i, line in enumerate(f):
            try:
                value = json.loads(line)
            except json.JSONDecodeError:
                break  # only the last line can be torn, and its run is not finished
            if i == 0 and "journal" in value:
                detail = bool(value.get("detail"))
            else:
                rows.append(value)
    return detail, rows


def _plain(value: Any) -> Any:
    """JSON for the numpy scalars and arrays a row may hold."""
    if hasattr(value, "tolist"):
        return value.tolist()
    return str(value)


def finished_ids(out: str | os.PathLike, kind: str = "summary") -> set[str]:
    """Run ids that finished (``summary``; ``parts`` is the same) or failed (``errors``).

    Read while a sweep runs, this counts the rows of its journal too (the runs finished
    since its last batch); a failed run that has since finished is not an error.
    """
    ok = read_ids(table_files(out, "summary"))
    bad = read_ids(table_files(out, "errors"))
    for path in sorted(root(out).glob("journal-*.jsonl")) if root(out).is_dir() else []:
        for row in read_journal(path)[1]:
            if row.get("status") == "ok":
                ok.add(str(row.get("run_id")))
            else:
                bad.add(str(row.get("run_id")))
    return bad - ok if kind == "errors" else ok
