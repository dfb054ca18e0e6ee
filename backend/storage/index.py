"""The SQLite index of trajectories and runs. Small writes from a few
threads, so one connection behind a lock.

The run files are the record; the index is their catalogue. Opening it checks
it first (`CorruptIndex`, one line: what and where), then re-indexes any run
file in `runs/` that it does not list, from the file's own attributes (an
emptied or replaced index must never let a new run take an old run's number).
Run paths are stored relative to the storage folder, so a moved or copied
folder serves its runs; absolute paths of older indexes are migrated on open.
`RunRow.path` is always the absolute path of the file as it is now.

The file's schema and checks are in index_schema, the rows in index_rows, re-indexing in
index_reindex.
"""

from __future__ import annotations

import contextlib
import json
import logging
import sqlite3
import threading
import time
import uuid as uuidlib
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from smalab.backend.storage import index_reindex, runnotes
from smalab.backend.storage.errors import CorruptIndex, StorageError, StorageFull
from smalab.backend.storage.index_rows import (
    FINAL_STATES,
    RUN_COLS,
    TRAJ_COLS,
    RunRow,
    TrajectoryRow,
    run_row,
    trajectory_row,
)
from smalab.backend.storage.index_schema import check_header, db_error, give_uuids, open_read_only, prepare
from smalab.backend.storage.space import free_bytes

log = logging.getLogger("smalab")

FULL_BYTES = 1_000_000  # below this free, a failure to open the index is the disk's, not the index's


class Index:
    def __init__(self, path: Path, reindex: bool = True) -> None:
        self.path = path
        self.folder = path.parent  # the storage folder: run paths are stored relative to it
        self.reindexed: list[Path] = []  # run files found on open that the index did not list
        self.unreadable: list[tuple[Path, str]] = []  # run files found on open that could not be read
        self._lock = threading.Lock()
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise StorageError(f"storage folder {path.parent}: cannot be made: {exc}") from None
        check_header(path)
        self.read_only: str | None = None  # why the index cannot be written (the disk is full), else None
        try:
            self._db = sqlite3.connect(path, check_same_thread=False, isolation_level=None)
            prepare(self._db, path)
            self._migrate_paths()
            give_uuids(self._db)
        except sqlite3.Error as exc:
            with contextlib.suppress(Exception):
                self._db.close()
            free = free_bytes(self.folder)
            if free < FULL_BYTES:  # SQLite could not make its WAL/shm files
                self.read_only = f"the disk holding {self.folder} is full ({free} bytes free)"
                self._db = open_read_only(path, self.read_only, exc)
            else:
                err = db_error(path, exc)
                if type(err) is StorageError:  # an index that opens but will not read is damaged
                    err = CorruptIndex(path, str(exc))
                raise err from None
        except StorageError:
            self._db.close()
            raise
        have = {row[1] for row in self._db.execute("PRAGMA table_info(runs)")}
        self._run_cols = ", ".join(  # a read-only older index lacks the newer columns: read them as NULL
            c if c in have else f"NULL AS {c}" for c in RUN_COLS.split(", ")
        )
        if reindex:
            for p in runnotes.remove_stale_copies(self.folder / "runs"):
                log.warning("removed %s: a note's copy a stopped server left (its run file is whole)", p)
            try:
                self.reindex_files()
            except StorageFull as exc:  # the files stay (a new run never overwrites one); said at start-up
                log.error("%s: run files not re-indexed", exc)

    @contextlib.contextmanager
    def locked(self) -> Iterator[sqlite3.Connection]:
        """The connection, under the lock, with sqlite errors as storage errors naming the index."""
        with self._lock:
            try:
                yield self._db
            except sqlite3.Error as exc:
                if self.read_only is not None and "readonly" in str(exc):
                    raise StorageFull(f"index {self.path} is read-only: {self.read_only}") from None
                raise db_error(self.path, exc) from None

    def close(self) -> None:
        with self._lock:
            self._db.close()

    # -- paths ------------------------------------------------------------
    def relative(self, path: Path) -> str:
        """A run file's path as stored: relative to the storage folder when inside it."""
        p = Path(path)
        try:
            return p.resolve().relative_to(self.folder.resolve()).as_posix()
        except ValueError:
            return str(p)

    def absolute(self, stored: str) -> Path:
        """A stored path as the file's path now (an old absolute path outside the folder whose
        file is in this folder's runs/ is taken to mean that file: the folder was moved)."""
        if not stored:
            return self.folder / "runs" / "missing.h5"
        p = Path(stored)
        if not p.is_absolute():
            return self.folder.resolve() / p
        here = self.folder.resolve() / "runs" / p.name
        if not p.exists() and here.exists():
            return here
        return p

    def _migrate_paths(self) -> None:
        """Absolute paths (older indexes) to paths relative to the storage folder."""
        rows = self._db.execute("SELECT id, path FROM runs WHERE path LIKE '/%'").fetchall()
        for rid, stored in rows:
            rel = self.relative(self.absolute(stored))
            if rel != stored:
                self._db.execute("UPDATE runs SET path = ? WHERE id = ?", (rel, rid))
        if rows:
            log.info("index %s: %d run paths made relative to the storage folder", self.path, len(rows))

    def restore_rows(self, table: str, rows: list[dict[str, Any]]) -> int:
        """Put rows read back from a damaged index into this one (`repair`), keeping their
        ids; a run that was queued is stopped (it would otherwise start by itself)."""
        if table not in ("trajectories", "runs"):
            raise ValueError(table)
        n = 0
        with self.locked() as db:
            have = {r[1] for r in db.execute(f"PRAGMA table_info({table})")}
            for row in rows:
                row = {k: v for k, v in row.items() if k in have}
                if table == "runs" and row.get("state") == "queued":
                    row.update(state="stopped", reason="cancelled: the index was rebuilt")
                cols = ", ".join(row)
                marks = ", ".join("?" for _ in row)
                cur = db.execute(
                    f"INSERT OR IGNORE INTO {table} ({cols}) VALUES ({marks})", tuple(row.values())
                )
                n += cur.rowcount
            if table == "runs":
                self._migrate_paths()
        return n

    def reindex_files(self) -> list[Path]:
        """Add a row for every run file in runs/ that no run lists, from the file's own
        attributes; returns them (also in `reindexed`; unreadable ones in `unreadable`)."""
        return index_reindex.reindex_files(self)

    # -- trajectories ---------------------------------------------------
    def add_trajectory(self, name: str | None, kind: str, duration_s: float, spec: dict[str, Any]) -> int:
        with self.locked() as db:
            cur = db.execute(
                "INSERT INTO trajectories (created_s, name, kind, duration_s, spec) VALUES (?, ?, ?, ?, ?)",
                (time.time(), name, kind, duration_s, json.dumps(spec)),
            )
            assert cur.lastrowid is not None
            return cur.lastrowid

    def trajectory(self, tid: int) -> TrajectoryRow | None:
        with self.locked() as db:
            row = db.execute(
                f"SELECT {TRAJ_COLS} FROM trajectories WHERE id = ? AND NOT deleted",
                (tid,),
            ).fetchone()
        return trajectory_row(row) if row else None

    def trajectories(self) -> list[TrajectoryRow]:
        with self.locked() as db:
            rows = db.execute(
                f"SELECT {TRAJ_COLS} FROM trajectories WHERE NOT deleted ORDER BY id"
            ).fetchall()
        return [trajectory_row(r) for r in rows]

    def delete_trajectory(self, tid: int) -> bool:
        """Hide a trajectory (runs that used it keep their copy in their file)."""
        with self.locked() as db:
            cur = db.execute("UPDATE trajectories SET deleted = 1 WHERE id = ? AND NOT deleted", (tid,))
            return cur.rowcount > 0

    # -- runs -------------------------------------------------------------
    def add_run(
        self,
        trajectory_id: int,
        controller: str,
        seed: int | None,
        preheat: bool,
        duration_s: float,
        gains: dict[str, Any],
        path_for: Any,
        purpose: str = "run",
        job: dict[str, Any] | None = None,
        wires: list[dict[str, Any]] | None = None,
        metadata: dict[str, Any] | None = None,
        versions: dict[str, Any] | None = None,
    ) -> int:
        with self.locked() as db:
            cur = db.execute(
                "INSERT INTO runs (created_s, trajectory_id, controller, state, seed, preheat, duration_s,"
                " gains, path, purpose, job, wires, uuid, metadata, versions)"
                " VALUES (?, ?, ?, 'queued', ?, ?, ?, ?, '', ?, ?, ?, ?, ?, ?)",
                (
                    time.time(), trajectory_id, controller, seed, int(preheat), duration_s, json.dumps(gains),
                    purpose, json.dumps(job) if job is not None else None,
                    json.dumps(wires) if wires is not None else None, str(uuidlib.uuid4()),
                    json.dumps(metadata or {}, ensure_ascii=False),
                    json.dumps(versions) if versions is not None else None,
                ),
            )  # fmt: skip
            rid = cur.lastrowid
            assert rid is not None
            db.execute("UPDATE runs SET path = ? WHERE id = ?", (self.relative(path_for(rid)), rid))
            return rid

    def update_run(self, rid: int, **fields: Any) -> None:
        if "metrics" in fields and fields["metrics"] is not None:
            fields["metrics"] = json.dumps(fields["metrics"])
        if "gains" in fields:
            fields["gains"] = json.dumps(fields["gains"])
        if "job" in fields and fields["job"] is not None:
            fields["job"] = json.dumps(fields["job"])
        if "versions" in fields and fields["versions"] is not None:
            fields["versions"] = json.dumps(fields["versions"])
        if "wires" in fields and fields["wires"] is not None:
            fields["wires"] = json.dumps(fields["wires"])
        if "metadata" in fields:
            fields["metadata"] = json.dumps(fields["metadata"] or {}, ensure_ascii=False)
        cols = ", ".join(f"{k} = ?" for k in fields)
        with self.locked() as db:
            db.execute(f"UPDATE runs SET {cols} WHERE id = ?", (*fields.values(), rid))

    def run(self, rid: int) -> RunRow | None:
        with self.locked() as db:
            row = db.execute(f"SELECT {self._run_cols} FROM runs WHERE id = ?", (rid,)).fetchone()
        return run_row(row, self.absolute) if row else None

    def runs(self) -> list[RunRow]:
        with self.locked() as db:
            rows = db.execute(f"SELECT {self._run_cols} FROM runs ORDER BY id").fetchall()
        return [run_row(r, self.absolute) for r in rows]

    def search(self, q: str | None = None, tags: Sequence[str] = ()) -> list[RunRow]:
        """Runs whose metadata holds every tag in `tags` and, if `q` is given, whose metadata
        (any field's text, extra keys' values too) or uuid contains `q`
        (case-insensitive)."""
        needle = q.casefold() if q else None
        out = []
        for run in self.runs():
            have = run.metadata.get("tags") or []
            if any(t not in have for t in tags):
                continue
            if needle is not None:
                hay = json.dumps(run.metadata, ensure_ascii=False) + " " + run.uuid
                if needle not in hay.casefold():
                    continue
            out.append(run)
        return out

    def unfinished(self) -> list[RunRow]:
        return [r for r in self.runs() if r.state not in FINAL_STATES]
