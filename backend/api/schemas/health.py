"""Health, safety, the session and the lease."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from smalab.backend.api.schemas.base import _In


class Lateness(BaseModel):
    p50: float
    p99: float
    p999: float
    max: float


class SimClockHealth(BaseModel):
    asked_x: float = Field(description="the asked --sim-speed, x real time")
    actual_x: float | None = Field(description="the simulated clock's speed over the last 0.5 s, x real time")
    ratio: float | None = Field(description="actual_x / asked_x: below 1 when the loop cannot keep up")
    slowed_s: float = Field(description="wall time the simulated clock fell behind since the loop started, s")
    note: str | None = Field(description='e.g. "running at 31x of the asked 40x: the loop cannot keep up"')


class LoopHealth(BaseModel):
    rate_hz: float
    ticks: int
    late_ticks: int
    lateness_us: Lateness
    realtime: dict[str, bool]
    restarts: int
    pid: int | None = Field(None, description="the loop process's id")
    events_dropped: int = Field(0, description="routine loop events (stats) dropped while the backend lagged")
    gc_max_us: float = Field(0.0, description="the loop process's longest garbage collection, µs")
    sim_clock: SimClockHealth | None = Field(
        None,
        description="with the simulated rig: a loop that cannot keep the asked speed slows the simulated "
        "clock instead of tripping; null with a real driver (a stall there trips the rig)",
    )


class SafetyPublic(BaseModel):
    tripped: bool
    reason: str | None
    max_temperature_C: float
    duty_limit: float


class LeasePublic(BaseModel):
    holder: str
    expires_in_s: float
    yours: bool = Field(False, description="the request's X-Lease header is this lease's token")


class StorageHealth(BaseModel):
    read_only: bool = Field(
        description="no new run may start (free space below the margin, e.g. a full disk at start-up); "
        "stored runs are still served"
    )
    reason: str | None = Field(description="why, with the figures")
    free_mb: float | None = Field(description="free space on the storage folder's file system, MB (10^6 B)")
    min_free_mb: float = Field(description="the margin below which it is read-only, MB")


class CalibrationHealth(BaseModel):
    version: int | None = Field(description="the calibration in use (null: the rig file's values)")
    problem: str | None = Field(
        description="why the active calibration cannot be used (a bad file): the rig file's values are used"
    )


class HealthPublic(BaseModel):
    status: Literal["ok", "degraded"]
    version: str
    driver: str
    rig: str = Field(description="the rig's name")
    driver_error: str | None = Field(None, description="why the rig's driver would not open")
    n_wires: int
    sim_speed: float
    safety: SafetyPublic
    run_id: int | None
    loop: LoopHealth
    lease: LeasePublic | None
    viser_url: str | None = Field(None, description="the 3D view: a path on this server (/view/)")
    storage: StorageHealth
    calibration: CalibrationHealth
    latest: dict[str, Any]


class SessionPublic(BaseModel):
    token_required: bool = Field(description="changes need 'Authorization: Bearer <token>' here")
    signed_in: bool = Field(description="this request carried the right token (or none is needed)")


class LeaseCreate(_In):
    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [{"holder": "alice's panel"}]})
    holder: str = Field(min_length=1, max_length=80)


class LeaseGranted(LeasePublic):
    token: str = Field(description="send as the X-Lease header with every change")


class SafetyAction(BaseModel):
    detail: str
    safety: SafetyPublic


class StallRequest(_In):
    ms: float = Field(gt=0, le=5000)
