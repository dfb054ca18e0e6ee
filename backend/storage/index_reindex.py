"""Re-indexing: a row for every run file in the storage folder's runs/ that the index does
not list, from the file's own attributes (an emptied or replaced index must never let a new run
take an old run's number)."""

from __future__ import annotations

import json
import logging
import re
import uuid as uuidlib
from pathlib import Path
from typing import TYPE_CHECKING, Any

from smalab.backend.storage import runfile
from smalab.backend.storage.errors import CorruptRunFile
from smalab.backend.storage.index_rows import FINAL_STATES

if TYPE_CHECKING:
    from smalab.backend.storage.index import Index

log = logging.getLogger("smalab")

RUN_FILE = re.compile(r"^run-(\d+)\.h5$")


def reindex_files(index: Index) -> list[Path]:
    """Add a row to `index` for every run file in runs/ that no run lists, from the file's own
    attributes; returns them (also in `reindexed`; unreadable ones in `unreadable`)."""
    runs = index.folder / "runs"
    if not runs.is_dir():
        return []
    with index.locked() as db:
        known = {index.absolute(r[0]).name for r in db.execute("SELECT path FROM runs")}
        top = max((int(m.group(1)) for p in runs.iterdir() if (m := RUN_FILE.match(p.name))), default=0)
    found: list[Path] = []
    for p in sorted(runs.iterdir()):
        if RUN_FILE.match(p.name) is None or p.name in known:
            continue
        try:
            attrs = runfile.read_attrs(p)
        except CorruptRunFile as exc:
            log.error("%s: not re-indexed (its number stays taken)", exc)
            index.unreadable.append((p, exc.why))
            continue
        add_from_file(index, p, attrs)
        found.append(p)
        log.warning("run file %s was not in the index: re-indexed from its attributes", p)
    with index.locked() as db:  # new runs are numbered past every file there, listed or not
        seq = db.execute("SELECT seq FROM sqlite_sequence WHERE name = 'runs'").fetchone()
        if seq is None:
            db.execute("INSERT INTO sqlite_sequence (name, seq) VALUES ('runs', ?)", (top,))
        elif seq[0] < top:
            db.execute("UPDATE sqlite_sequence SET seq = ? WHERE name = 'runs'", (top,))
    index.reindexed += found
    return found


def add_from_file(index: Index, path: Path, attrs: dict[str, Any]) -> int:
    """A run row (and its trajectory's, unless the index has it) from a run file's attributes."""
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
    with index.locked() as db:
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
            "path": index.relative(path),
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
