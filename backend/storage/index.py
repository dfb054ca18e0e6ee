"""The SQLite index of trajectories and runs. Small writes from a few
threads, so one connection behind a lock.

The run files are the record; the index is their catalogue. Opening it checks
it first (`CorruptIndex`, one line: what and where), then re-indexes any run
file in `runs/` that it does not list, from the file's own attributes (an
emptied or replaced index must never let a new run take an old run's number).
Run paths are stored relative to the storage folder, so a moved or copied
folder serves its runs; absolute paths of older indexes are migrated on open.
`RunRow.path` is always the absolute path of the file as it is now.
"""

from __future__ import annotations

import contextlib
import json
import logging
import re
import sqlite3
import threading
import time
import uuid as uuidlib
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import quote

from smalab.backend.storage import runfile, runnotes
from smalab.backend.storage.errors import CorruptIndex, CorruptRunFile, StorageError, StorageFull
from smalab.backend.storage.space import free_bytes

log = logging.getLogger("smalab")

SQLITE_HEADER = b"SQLite format 3\x00"
FULL_BYTES = 1_000_000  # below this free, a failure to open the index is the disk's, not the index's
RUN_FILE = re.compile(r"^run-(\d+)\.h5$")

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
_ADDED_RUN_COLUMNS = {
    "purpose": "TEXT NOT NULL DEFAULT 'run'",
    "calibration_version": "INTEGER",
    "job": "TEXT",
    "wires": "TEXT",  # the run's per-wire programs (JSON), each with its own copy of its trajectory
    "uuid": "TEXT",  # unique across storage folders (ids are not); older rows get one on open
    "metadata": "TEXT",  # the researcher's free-form metadata (JSON object)
    "versions": "TEXT",  # the software that recorded it (JSON), see storage.provenance
}

FINAL_STATES = ("complete", "stopped", "tripped", "incomplete")


@dataclass(frozen=True)
class TrajectoryRow:
    id: int
    created_s: float
    name: str | None
    kind: str
    duration_s: float
    spec: dict[str, Any]


@dataclass(frozen=True)
class RunRow:
    id: int
    created_s: float
    trajectory_id: int
    controller: str
    state: str
    reason: str | None
    seed: int | None
    preheat: bool
    started_s: float | None
    ended_s: float | None
    progress: float
    duration_s: float
    metrics: list[dict[str, Any]] | None
    gains: dict[str, Any]
    path: str
    purpose: str = "run"  # "run", or "calibration_thermal" for an identification job
    calibration_version: int | None = None  # the rig calibration its controller used (None: the rig file's)
    job: dict[str, Any] | None = None  # an identification job's plan, state and result
    wires: list[dict[str, Any]] | None = None  # per-wire programs (None: trajectory_id on every wire)
    uuid: str = ""
    metadata: dict[str, Any] = field(default_factory=dict)  # sample, operator, notes, tags, ...
    versions: dict[str, Any] | None = None  # smalab, numpy, scipy, h5py, git commit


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


def _db_error(path: Path, exc: sqlite3.Error) -> StorageError:
    """An sqlite3 error as a storage error naming the index (StorageFull for a full disk)."""
    text = str(exc)
    if "full" in text or getattr(exc, "sqlite_errorcode", None) == sqlite3.SQLITE_FULL:
        return StorageFull(f"index {path}: the disk is full ({text})")
    if isinstance(exc, sqlite3.DatabaseError) and (
        "malformed" in text or "not a database" in text or "corrupt" in text
    ):
        return CorruptIndex(path, text)
    return StorageError(f"index {path}: {text}")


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
            self._open()
        except sqlite3.Error as exc:
            with contextlib.suppress(Exception):
                self._db.close()
            if free_bytes(self.folder) < FULL_BYTES:  # SQLite could not make its WAL/shm files
                self._open_read_only(exc)
            else:
                err = _db_error(path, exc)
                if type(err) is StorageError:  # an index that opens but will not read is damaged
                    err = CorruptIndex(path, str(exc))
                raise err from None
        except StorageError:
            self._db.close()
            raise
        have = {row[1] for row in self._db.execute("PRAGMA table_info(runs)")}
        self._run_cols = ", ".join(  # a read-only older index lacks the newer columns: read them as NULL
            c if c in have else f"NULL AS {c}" for c in self._RUN_COLS.split(", ")
        )
        if reindex:
            for p in runnotes.remove_stale_copies(self.folder / "runs"):
                log.warning("removed %s: a note's copy a stopped server left (its run file is whole)", p)
            try:
                self.reindex_files()
            except StorageFull as exc:  # the files stay (a new run never overwrites one); said at start-up
                log.error("%s: run files not re-indexed", exc)

    def _open_read_only(self, exc: sqlite3.Error) -> None:
        """The disk is full: the index as it is on disk, for reading only (writes raise StorageFull)."""
        self.read_only = f"the disk holding {self.folder} is full ({free_bytes(self.folder)} bytes free)"
        log.error("index %s: %s (%s): opened read-only", self.path, self.read_only, exc)
        uri = f"file:{quote(str(self.path.resolve()))}"
        db: sqlite3.Connection | None = None
        if self.path.exists() and self.path.stat().st_size > 0:
            wal = self.path.with_name(self.path.name + "-wal")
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
                    raise CorruptIndex(self.path, "; ".join(str(r[0]) for r in rows[:3]))
                break
            if db is None:
                raise StorageFull(f"index {self.path}: {self.read_only}, and it cannot be read ({exc})")
        else:  # no index yet, and no room for one: an empty one in memory
            db = sqlite3.connect(":memory:", check_same_thread=False, isolation_level=None)
            db.executescript(SCHEMA)
        db.execute("PRAGMA query_only = ON")
        self._db = db

    def _open(self) -> None:
        rows = self._db.execute("PRAGMA quick_check").fetchall()
        if rows != [("ok",)]:
            raise CorruptIndex(self.path, "; ".join(str(r[0]) for r in rows[:3]))
        mode = self._db.execute("PRAGMA journal_mode").fetchone()[0]
        if mode != "wal":
            self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=NORMAL")
        tables = {r[0] for r in self._db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        if not {"trajectories", "runs"} <= tables:
            self._db.executescript(SCHEMA)
        have = {row[1] for row in self._db.execute("PRAGMA table_info(runs)")}
        for name, decl in _ADDED_RUN_COLUMNS.items():
            if name not in have:
                self._db.execute(f"ALTER TABLE runs ADD COLUMN {name} {decl}")
        self._migrate_paths()
        for (rid,) in self._db.execute("SELECT id FROM runs WHERE uuid IS NULL").fetchall():
            self._db.execute("UPDATE runs SET uuid = ? WHERE id = ?", (str(uuidlib.uuid4()), rid))

    @contextlib.contextmanager
    def _locked(self) -> Iterator[sqlite3.Connection]:
        """The connection, under the lock, with sqlite errors as storage errors naming the index."""
        with self._lock:
            try:
                yield self._db
            except sqlite3.Error as exc:
                if self.read_only is not None and "readonly" in str(exc):
                    raise StorageFull(f"index {self.path} is read-only: {self.read_only}") from None
                raise _db_error(self.path, exc) from None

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
        with self._locked() as db:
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

    # -- run files the index does not list ----------------------------------
    def reindex_files(self) -> list[Path]:
        """Add a row for every run file in runs/ that no run lists, from the file's own
        attributes; returns them (also in `reindexed`; unreadable ones in `unreadable`)."""
        runs = self.folder / "runs"
        if not runs.is_dir():
            return []
        with self._locked() as db:
            known = {self.absolute(r[0]).name for r in db.execute("SELECT path FROM runs")}
            top = max((int(m.group(1)) for p in runs.iterdir() if (m := RUN_FILE.match(p.name))), default=0)
        found: list[Path] = []
        for p in sorted(runs.iterdir()):
            if RUN_FILE.match(p.name) is None or p.name in known:
                continue
            try:
                attrs = runfile.read_attrs(p)
            except CorruptRunFile as exc:
                log.error("%s: not re-indexed (its number stays taken)", exc)
                self.unreadable.append((p, exc.why))
                continue
            self._add_from_file(p, attrs)
            found.append(p)
            log.warning("run file %s was not in the index: re-indexed from its attributes", p)
        with self._locked() as db:  # new runs are numbered past every file there, listed or not
            seq = db.execute("SELECT seq FROM sqlite_sequence WHERE name = 'runs'").fetchone()
            if seq is None:
                db.execute("INSERT INTO sqlite_sequence (name, seq) VALUES ('runs', ?)", (top,))
            elif seq[0] < top:
                db.execute("UPDATE sqlite_sequence SET seq = ? WHERE name = 'runs'", (top,))
        self.reindexed += found
        return found

    def _add_from_file(self, path: Path, attrs: dict[str, Any]) -> int:
        spec = _json(attrs.get("trajectory"))
        spec = spec if isinstance(spec, dict) else {}
        metrics = _json(attrs.get("metrics"))
        state = str(attrs.get("state", "incomplete"))
        if state not in (*FINAL_STATES, "running"):
            state = "incomplete"  # e.g. "running (snapshot)"; "running" stays, for recovery to finish
        mtime = path.stat().st_mtime
        created = float(attrs.get("created", mtime))
        cal = attrs.get("calibration_version")
        want = attrs.get("run_id")
        with self._locked() as db:
            tid = next((i for i, text in db.execute("SELECT id, spec FROM trajectories")
                        if json.loads(text) == spec), None)  # fmt: skip
            if tid is None:
                tid = db.execute(
                    "INSERT INTO trajectories (created_s, name, kind, duration_s, spec)"
                    " VALUES (?, ?, ?, ?, ?)",
                    (created, spec.get("name"), str(spec.get("kind", "unknown")), _duration(spec),
                     json.dumps(spec)),
                ).lastrowid  # fmt: skip
            taken = db.execute("SELECT 1 FROM runs WHERE id = ?", (want,)).fetchone() is not None
            row = {
                "id": want if isinstance(want, int) and not taken else None,
                "created_s": created,
                "trajectory_id": tid,
                "controller": str(attrs.get("controller", "paper")),
                "state": state,
                "reason": attrs.get("reason") or None,
                "seed": attrs.get("seed"),
                "preheat": int(bool(attrs.get("preheat", 0))),
                "started_s": created,
                "ended_s": mtime if state in FINAL_STATES else None,
                "progress": 1.0 if state == "complete" else 0.0,
                "duration_s": _duration(spec),
                "metrics": json.dumps(metrics) if metrics else None,
                "gains": json.dumps(_json(attrs.get("gains")) or {}),
                "path": self.relative(path),
                "purpose": str(attrs.get("purpose", "run")),
                "calibration_version": cal if isinstance(cal, int) and cal else None,
                "uuid": str(attrs.get("uuid") or uuidlib.uuid4()),
                "metadata": json.dumps(_json(attrs.get("metadata")) or {}, ensure_ascii=False),
                "versions": json.dumps(_json(attrs.get("versions"))) if attrs.get("versions") else None,
            }
            cols = ", ".join(row)
            marks = ", ".join("?" for _ in row)
            rid = db.execute(f"INSERT INTO runs ({cols}) VALUES ({marks})", tuple(row.values())).lastrowid
            assert rid is not None
            return rid

    # -- trajectories ---------------------------------------------------
    def add_trajectory(self, name: str | None, kind: str, duration_s: float, spec: dict[str, Any]) -> int:
        with self._locked() as db:
            cur = db.execute(
                "INSERT INTO trajectories (created_s, name, kind, duration_s, spec) VALUES (?, ?, ?, ?, ?)",
                (time.time(), name, kind, duration_s, json.dumps(spec)),
            )
            assert cur.lastrowid is not None
            return cur.lastrowid

    _TRAJ_COLS = "id, created_s, name, kind, duration_s, spec"

    def _traj(self, row: tuple[Any, ...]) -> TrajectoryRow:
        return TrajectoryRow(row[0], row[1], row[2], row[3], row[4], json.loads(row[5]))

    def trajectory(self, tid: int) -> TrajectoryRow | None:
        with self._locked() as db:
            row = db.execute(
                f"SELECT {self._TRAJ_COLS} FROM trajectories WHERE id = ? AND NOT deleted",
                (tid,),
            ).fetchone()
        return self._traj(row) if row else None

    def trajectories(self) -> list[TrajectoryRow]:
        with self._locked() as db:
            rows = db.execute(
                f"SELECT {self._TRAJ_COLS} FROM trajectories WHERE NOT deleted ORDER BY id"
            ).fetchall()
        return [self._traj(r) for r in rows]

    def delete_trajectory(self, tid: int) -> bool:
        """Hide a trajectory (runs that used it keep their copy in their file)."""
        with self._locked() as db:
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
        with self._locked() as db:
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
        with self._locked() as db:
            db.execute(f"UPDATE runs SET {cols} WHERE id = ?", (*fields.values(), rid))

    _RUN_COLS = (
        "id, created_s, trajectory_id, controller, state, reason, seed, preheat, started_s, ended_s,"
        " progress, duration_s, metrics, gains, path, purpose, calibration_version, job, wires,"
        " uuid, metadata, versions"
    )

    def _run(self, r: tuple[Any, ...]) -> RunRow:
        return RunRow(
            r[0], r[1], r[2], r[3], r[4], r[5], r[6], bool(r[7]), r[8], r[9], r[10], r[11],
            json.loads(r[12]) if r[12] else None, json.loads(r[13]), str(self.absolute(r[14])), r[15], r[16],
            json.loads(r[17]) if r[17] else None, json.loads(r[18]) if r[18] else None,
            r[19] or "", json.loads(r[20]) if r[20] else {}, json.loads(r[21]) if r[21] else None,
        )  # fmt: skip

    def run(self, rid: int) -> RunRow | None:
        with self._locked() as db:
            row = db.execute(f"SELECT {self._run_cols} FROM runs WHERE id = ?", (rid,)).fetchone()
        return self._run(row) if row else None

    def runs(self) -> list[RunRow]:
        with self._locked() as db:
            rows = db.execute(f"SELECT {self._run_cols} FROM runs ORDER BY id").fetchall()
        return [self._run(r) for r in rows]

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


def _json(value: Any) -> Any:
    """An attribute stored as JSON text, decoded (None if it is not JSON)."""
    if not isinstance(value, str):
        return value
    try:
        return json.loads(value)
    except json.JSONDecodeError:
        return None


def _duration(spec: dict[str, Any]) -> float:
    """A trajectory's planned length from its spec, s (0 when it cannot be told), for re-indexing."""
    try:
        kind = spec.get("kind")
        if kind == "steps":
            return float(sum(float(s["hold_s"]) for s in spec["steps"]))
        if kind == "polynomial":
            return float(spec["duration_s"])
        if kind == "table":
            return float(spec["t_s"][-1]) if spec["t_s"] else 0.0
        if kind == "open_loop":
            if spec.get("segments"):
                return float(sum(float(s["duration_s"]) for s in spec["segments"]))
            return float(spec.get("duration_s") or 0.0)
    except (KeyError, TypeError, ValueError, IndexError):
        pass
    return 0.0
