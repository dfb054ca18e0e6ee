"""The index's SQLite file: its schema and the columns added since (migrated on open), the
checks on open (a damaged index is a CorruptIndex naming it) and the read-only opening when
the disk is full."""

from __future__ import annotations

import logging
import sqlite3
import uuid as uuidlib
from pathlib import Path
from urllib.parse import quote

from smalab.backend.storage.errors import CorruptIndex, StorageError, StorageFull

log = logging.getLogger("smalab")

SQLITE_HEADER = b"SQLite format 3\x00"

SCHEMA = """
CREATE TABLE IF NOT EXISTS trajectories (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    created_s REAL NOT NULL,
    name TEXT,
    kind TEXT NOT NULL,
    duration_s REAL NOT NULL,
    spec TEXT NOT NULL,
    deleted INTEGER NOT NULL DEFAULT 0
);
CREATE TABLE IF NOT EXISTS runs (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    created_s REAL NOT NULL,
    trajectory_id INTEGER NOT NULL,
    controller TEXT NOT NULL,
    state TEXT NOT NULL,
    reason TEXT,
    seed INTEGER,
    preheat INTEGER NOT NULL,
    started_s REAL,
    ended_s REAL,
    progress REAL NOT NULL DEFAULT 0,
    duration_s REAL NOT NULL,
    metrics TEXT,
    gains TEXT NOT NULL,
    path TEXT NOT NULL,
    purpose TEXT NOT NULL DEFAULT 'run',
    calibration_version INTEGER,
    job TEXT
);
"""
# Columns added after the first release: an older index gets them on open.
ADDED_RUN_COLUMNS = {
    "purpose": "TEXT NOT NULL DEFAULT 'run'",
    "calibration_version": "INTEGER",
    "job": "TEXT",
    "wires": "TEXT",  # the run's per-wire programs (JSON), each with its own copy of its trajectory
    "uuid": "TEXT",  # unique across storage folders (ids are not); older rows get one on open
    "metadata": "TEXT",  # the researcher's free-form metadata (JSON object)
    "versions": "TEXT",  # the software that recorded it (JSON), see storage.provenance
}


def check_header(path: Path) -> None:
    """Raise CorruptIndex unless `path` is absent, empty, or starts as an SQLite database does."""
    try:
        with path.open("rb") as fh:
            head = fh.read(len(SQLITE_HEADER))
    except FileNotFoundError:
        return
    except OSError as exc:
        raise CorruptIndex(path, f"cannot be read: {exc.strerror or exc}") from None
    if head and head != SQLITE_HEADER:
        raise CorruptIndex(path, f"not an SQLite database (it starts {head[:16]!r})")


def db_error(path: Path, exc: sqlite3.Error) -> StorageError:
    """An sqlite3 error as a storage error naming the index (StorageFull for a full disk)."""
    text = str(exc)
    if "full" in text or getattr(exc, "sqlite_errorcode", None) == sqlite3.SQLITE_FULL:
        return StorageFull(f"index {path}: the disk is full ({text})")
    if isinstance(exc, sqlite3.DatabaseError) and (
        "malformed" in text or "not a database" in text or "corrupt" in text
    ):
        return CorruptIndex(path, text)
    return StorageError(f"index {path}: {text}")


def prepare(db: sqlite3.Connection, path: Path) -> None:
    """Check the index at `path` (CorruptIndex), make it WAL, and give it the tables and the
    columns it lacks."""
    rows = db.execute("PRAGMA quick_check").fetchall()
    if rows != [("ok",)]:
        raise CorruptIndex(path, "; ".join(str(r[0]) for r in rows[:3]))
    mode = db.execute("PRAGMA journal_mode").fetchone()[0]
    if mode != "wal":
        db.execute("PRAGMA journal_mode=WAL")
    db.execute("PRAGMA synchronous=NORMAL")
    tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    if not {"trajectories", "runs"} <= tables:
        db.executescript(SCHEMA)
    have = {row[1] for row in db.execute("PRAGMA table_info(runs)")}
    for name, decl in ADDED_RUN_COLUMNS.items():
        if name not in have:
            db.execute(f"ALTER TABLE runs ADD COLUMN {name} {decl}")


def give_uuids(db: sqlite3.Connection) -> None:
    """A uuid for every run of an older index that has none."""
    for (rid,) in db.execute("SELECT id FROM runs WHERE uuid IS NULL").fetchall():
        db.execute("UPDATE runs SET uuid = ? WHERE id = ?", (str(uuidlib.uuid4()), rid))


def open_read_only(path: Path, read_only: str, exc: sqlite3.Error) -> sqlite3.Connection:
    """The disk is full (`read_only` says so): the index as it is on disk, for reading only
    (writes raise StorageFull); with no index yet, an empty one in memory."""
    log.error("index %s: %s (%s): opened read-only", path, read_only, exc)
    uri = f"file:{quote(str(path.resolve()))}"
    db: sqlite3.Connection | None = None
    if path.exists() and path.stat().st_size > 0:
        wal = path.with_name(path.name + "-wal")
        mode = "mode=ro" if wal.exists() and wal.stat().st_size > 0 else "immutable=1"
        for query in dict.fromkeys((mode, "immutable=1")):
            try:
                db = sqlite3.connect(
                    f"{uri}?{query}", uri=True, check_same_thread=False, isolation_level=None
                )
                rows = db.execute("PRAGMA quick_check").fetchall()
            except sqlite3.Error:
                db = None
                continue
            if rows != [("ok",)]:
                db.close()
                raise CorruptIndex(path, "; ".join(str(r[0]) for r in rows[:3]))
            break
        if db is None:
            raise StorageFull(f"index {path}: {read_only}, and it cannot be read ({exc})")
    else:  # no index yet, and no room for one: an empty one in memory
        db = sqlite3.connect(":memory:", check_same_thread=False, isolation_level=None)
        db.executescript(SCHEMA)
    db.execute("PRAGMA query_only = ON")
    return db
