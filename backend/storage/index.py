"""The SQLite index of trajectories and runs. Small writes from a few
threads, so one connection behind a lock."""

from __future__ import annotations

import json
import sqlite3
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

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


class Index:
    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self._db = sqlite3.connect(path, check_same_thread=False, isolation_level=None)
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=NORMAL")
        self._db.executescript(SCHEMA)
        have = {row[1] for row in self._db.execute("PRAGMA table_info(runs)")}
        for name, decl in _ADDED_RUN_COLUMNS.items():
            if name not in have:
                self._db.execute(f"ALTER TABLE runs ADD COLUMN {name} {decl}")
        self._lock = threading.Lock()

    def close(self) -> None:
        with self._lock:
            self._db.close()

    # -- trajectories ---------------------------------------------------
    def add_trajectory(self, name: str | None, kind: str, duration_s: float, spec: dict[str, Any]) -> int:
        with self._lock:
            cur = self._db.execute(
                "INSERT INTO trajectories (created_s, name, kind, duration_s, spec) VALUES (?, ?, ?, ?, ?)",
                (time.time(), name, kind, duration_s, json.dumps(spec)),
            )
            assert cur.lastrowid is not None
            return cur.lastrowid

    _TRAJ_COLS = "id, created_s, name, kind, duration_s, spec"

    def _traj(self, row: tuple[Any, ...]) -> TrajectoryRow:
        return TrajectoryRow(row[0], row[1], row[2], row[3], row[4], json.loads(row[5]))

    def trajectory(self, tid: int) -> TrajectoryRow | None:
        with self._lock:
            row = self._db.execute(
                f"SELECT {self._TRAJ_COLS} FROM trajectories WHERE id = ? AND NOT deleted",
                (tid,),
            ).fetchone()
        return self._traj(row) if row else None

    def trajectories(self) -> list[TrajectoryRow]:
        with self._lock:
            rows = self._db.execute(
                f"SELECT {self._TRAJ_COLS} FROM trajectories WHERE NOT deleted ORDER BY id"
            ).fetchall()
        return [self._traj(r) for r in rows]

    def delete_trajectory(self, tid: int) -> bool:
        """Hide a trajectory (runs that used it keep their copy in their file)."""
        with self._lock:
            cur = self._db.execute("UPDATE trajectories SET deleted = 1 WHERE id = ? AND NOT deleted", (tid,))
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
    ) -> int:
        with self._lock:
            cur = self._db.execute(
                "INSERT INTO runs (created_s, trajectory_id, controller, state, seed, preheat, duration_s,"
                " gains, path, purpose, job, wires) VALUES (?, ?, ?, 'queued', ?, ?, ?, ?, '', ?, ?, ?)",
                (
                    time.time(), trajectory_id, controller, seed, int(preheat), duration_s, json.dumps(gains),
                    purpose, json.dumps(job) if job is not None else None,
                    json.dumps(wires) if wires is not None else None,
                ),
            )  # fmt: skip
            rid = cur.lastrowid
            assert rid is not None
            self._db.execute("UPDATE runs SET path = ? WHERE id = ?", (str(path_for(rid)), rid))
            return rid

    def update_run(self, rid: int, **fields: Any) -> None:
        if "metrics" in fields and fields["metrics"] is not None:
            fields["metrics"] = json.dumps(fields["metrics"])
        if "gains" in fields:
            fields["gains"] = json.dumps(fields["gains"])
        if "job" in fields and fields["job"] is not None:
            fields["job"] = json.dumps(fields["job"])
        cols = ", ".join(f"{k} = ?" for k in fields)
        with self._lock:
            self._db.execute(f"UPDATE runs SET {cols} WHERE id = ?", (*fields.values(), rid))

    _RUN_COLS = (
        "id, created_s, trajectory_id, controller, state, reason, seed, preheat, started_s, ended_s,"
        " progress, duration_s, metrics, gains, path, purpose, calibration_version, job, wires"
    )

    def _run(self, r: tuple[Any, ...]) -> RunRow:
        return RunRow(
            r[0], r[1], r[2], r[3], r[4], r[5], r[6], bool(r[7]), r[8], r[9], r[10], r[11],
            json.loads(r[12]) if r[12] else None, json.loads(r[13]), r[14], r[15], r[16],
            json.loads(r[17]) if r[17] else None, json.loads(r[18]) if r[18] else None,
        )  # fmt: skip

    def run(self, rid: int) -> RunRow | None:
        with self._lock:
            row = self._db.execute(f"SELECT {self._RUN_COLS} FROM runs WHERE id = ?", (rid,)).fetchone()
        return self._run(row) if row else None

    def runs(self) -> list[RunRow]:
        with self._lock:
            rows = self._db.execute(f"SELECT {self._RUN_COLS} FROM runs ORDER BY id").fetchall()
        return [self._run(r) for r in rows]

    def unfinished(self) -> list[RunRow]:
        return [r for r in self.runs() if r.state not in FINAL_STATES]
