"""The index's rows as the rest of SMA Lab sees them (TrajectoryRow, RunRow), and how a
row read from SQLite becomes one."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

FINAL_STATES = ("complete", "stopped", "tripped", "incomplete")
# A run in one of these has not ended: waiting in the queue, its heating being planned, or on the rig.
LIVE_STATES = ("queued", "planning", "running")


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


TRAJ_COLS = "id, created_s, name, kind, duration_s, spec"
RUN_COLS = (
    "id, created_s, trajectory_id, controller, state, reason, seed, preheat, started_s, ended_s,"
    " progress, duration_s, metrics, gains, path, purpose, calibration_version, job, wires,"
    " uuid, metadata, versions"
)


def trajectory_row(row: tuple[Any, ...]) -> TrajectoryRow:
    """A row of TRAJ_COLS."""
    return TrajectoryRow(row[0], row[1], row[2], row[3], row[4], json.loads(row[5]))


def run_row(r: tuple[Any, ...], absolute: Callable[[str], Path]) -> RunRow:
    """A row of RUN_COLS; `absolute` makes its stored path the file's path now."""
    return RunRow(
        r[0], r[1], r[2], r[3], r[4], r[5], r[6], bool(r[7]), r[8], r[9], r[10], r[11],
        json.loads(r[12]) if r[12] else None, json.loads(r[13]), str(absolute(r[14])), r[15], r[16],
        json.loads(r[17]) if r[17] else None, json.loads(r[18]) if r[18] else None,
        r[19] or "", json.loads(r[20]) if r[20] else {}, json.loads(r[21]) if r[21] else None,
    )  # fmt: skip
