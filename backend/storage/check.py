"""Opening run storage at start-up, and rebuilding a damaged index.

`open_storage` checks the folder before anything else starts: the index
(`CorruptIndex`: one line, what and where), the run files it does not list
(re-indexed from their own attributes), and the free space (below the margin
the storage is read-only: runs are served, no new run may start).
`repair_storage` (`smalab repair --storage DIR`) puts a damaged index aside,
renamed, and builds a new one: the rows that can still be read from the old
one, then every run file it does not list.
"""

from __future__ import annotations

import contextlib
import logging
import shutil
import sqlite3
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from smalab.backend.storage.errors import CorruptIndex, StorageError
from smalab.backend.storage.index import Index
from smalab.backend.storage.space import MB, free_bytes, shortage

log = logging.getLogger("smalab")

INDEX_NAME = "index.sqlite"
_SIDE_FILES = ("-wal", "-shm")  # SQLite's write-ahead log and its shared memory, beside the index


@dataclass
class Storage:
    """An opened storage folder: its index, and what the start-up check found."""

    folder: Path
    index: Index
    full: str | None = None  # why no new run may start (free space below the margin), else None
    free_mb: float = 0.0

    @property
    def reindexed(self) -> list[Path]:
        return self.index.reindexed

    @property
    def unreadable(self) -> list[tuple[Path, str]]:
        return self.index.unreadable

    def notes(self) -> list[str]:
        """What a user should be told at start-up, one line each."""
        out = []
        if self.full is not None:
            out.append(f"{self.full}: serving read-only (no new runs)")
        if self.reindexed:
            names = ", ".join(p.name for p in self.reindexed[:5]) + (
                " ..." if len(self.reindexed) > 5 else ""
            )
            out.append(f"{len(self.reindexed)} run files were not in the index; re-indexed: {names}")
        for path, why in self.unreadable:
            out.append(f"run file {path} cannot be read ({why}); kept, not listed")
        return out

    def close(self) -> None:
        self.index.close()


def open_storage(folder: Path, min_free_mb: float = 0.0) -> Storage:
    """Check and open a storage folder (made if missing). Raises CorruptIndex for an index
    that cannot be used, StorageError for a folder that cannot be made or read."""
    folder = Path(folder)
    try:
        (folder / "runs").mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise StorageError(f"storage folder {folder}: runs exists and is not a folder") from None
    except OSError as exc:
        raise StorageError(f"storage folder {folder}: cannot be made: {exc.strerror or exc}") from None
    full = shortage(folder, min_free_mb)
    index = Index(folder / INDEX_NAME)
    return Storage(folder, index, full, free_bytes(folder) / MB)


@dataclass
class RepairReport:
    index: Path
    rebuilt: bool
    aside: Path | None = None  # the damaged index, renamed
    why: str | None = None  # what was wrong with it
    salvaged: dict[str, int] = field(default_factory=dict)  # rows read back from it, per table
    reindexed: list[Path] = field(default_factory=list)
    unreadable: list[tuple[Path, str]] = field(default_factory=list)

    def lines(self) -> list[str]:
        if not self.rebuilt:
            out = [f"index {self.index} is sound; nothing rebuilt"]
        else:
            got = ", ".join(f"{n} {table}" for table, n in self.salvaged.items()) or "nothing"
            out = [
                f"index {self.index} was damaged ({self.why}); kept aside as {self.aside}",
                f"rebuilt: {got} read back from the old index",
            ]
        if self.reindexed:
            out.append(f"{len(self.reindexed)} run files re-indexed from their attributes")
        out += [f"run file {p} cannot be read ({why}); kept, not listed" for p, why in self.unreadable]
        return out


def repair_storage(folder: Path, rebuild: bool = False) -> RepairReport:
    """Rebuild a damaged index (or any index, with `rebuild`) from what can be read of it and
    from the run files. The old index is kept aside, renamed; no run file is changed.
    Stop the server first: this replaces the index under it."""
    folder = Path(folder)
    path = folder / INDEX_NAME
    if not folder.is_dir():
        raise StorageError(f"storage folder {folder} does not exist")
    why = "rebuilt on request"
    if not rebuild:
        try:
            index = Index(path)
        except CorruptIndex as exc:
            why = exc.why
        else:
            report = RepairReport(path, False, reindexed=index.reindexed, unreadable=index.unreadable)
            index.close()
            return report
    aside = path.with_name(f"{INDEX_NAME}.broken-{time.strftime('%Y%m%dT%H%M%S')}")
    while aside.exists():
        aside = aside.with_name(aside.name + "x")
    for side in ("", *_SIDE_FILES):
        src = path.with_name(path.name + side)
        if src.exists():
            src.rename(aside.with_name(aside.name + side))
    salvaged: dict[str, int] = {}
    index = Index(path, reindex=False)
    try:
        if aside.exists():
            salvaged = _salvage(aside, index)
        index.reindex_files()
        return RepairReport(path, True, aside, why, salvaged, index.reindexed, index.unreadable)
    finally:
        index.close()


def _salvage(broken: Path, index: Index) -> dict[str, int]:
    """Copy the rows that still read from a damaged index (each table up to its first damaged
    page), working on a copy so the damaged file stays as it was."""
    out: dict[str, int] = {}
    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp) / INDEX_NAME
        for side in ("", *_SIDE_FILES):
            src = broken.with_name(broken.name + side)
            if src.exists():
                shutil.copyfile(src, copy.with_name(copy.name + side))
        try:
            old = sqlite3.connect(copy)
        except sqlite3.Error:
            return out
        try:
            for table in ("trajectories", "runs"):
                rows = _readable_rows(old, table)
                out[table] = index.restore_rows(table, rows)
        finally:
            old.close()
    return out


def _readable_rows(db: sqlite3.Connection, table: str) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    with contextlib.suppress(sqlite3.Error):
        cur = db.execute(f"SELECT * FROM {table} ORDER BY id")
        names = [d[0] for d in cur.description]
        while True:
            row = cur.fetchone()
            if row is None:
                break
            rows.append(dict(zip(names, row, strict=True)))
    return rows
