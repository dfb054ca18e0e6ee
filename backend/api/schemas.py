"""Request and response models, named by their role (Create / Update / Public).

Every request model refuses unknown fields and non-finite numbers; lists come
wrapped as {data, count}.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

MAX_ID = 2**62


class _In(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class Message(BaseModel):
    detail: str = Field(description="What went wrong, in words")


# -- gains --------------------------------------------------------------------
class PaperGainsPublic(BaseModel):
    kp: float = Field(description="Kp, ms/°C")
    kd: float = Field(description="KD, ms per °C/ms")
    ki_coeff: float = Field(description="KI = ki_coeff * T_d")
    kt: float = Field(description="KT, ms/°C² and ms/°C³")
    band_ms: float = Field(description="rule 3: width at most dt_h + band_ms")
    boost_C: float = Field(description="rule 4: feed-forward only while e > boost_C")
    overshoot_factor: float = Field(description="rule 5: width = factor * dt_h while e < 0")
    integral_enable_C: float = Field(description="rule 1: integral on within this of the first value")


class PaperGainsUpdate(_In):
    kp: float | None = Field(None, ge=0, le=1000)
    kd: float | None = Field(None, ge=0, le=1e6)
    ki_coeff: float | None = Field(None, ge=0, le=0.01)
    kt: float | None = Field(None, ge=0, le=1e5)
    band_ms: float | None = Field(None, ge=0, le=200)
    boost_C: float | None = Field(None, ge=0, le=20)
    overshoot_factor: float | None = Field(None, ge=0, le=1)
    integral_enable_C: float | None = Field(None, ge=0, le=10)


class ModelGainsPublic(BaseModel):
    lead_s: float
    ki_per_s: float
    integral_max_C: float
    integral_enable_C: float
    max_rate_C_per_s: float
    observer_gain: float


class ModelGainsUpdate(_In):
    lead_s: float | None = Field(None, ge=0, le=5)
    ki_per_s: float | None = Field(None, ge=0, le=10)
    integral_max_C: float | None = Field(None, ge=0, le=10)
    integral_enable_C: float | None = Field(None, ge=0, le=10)
    max_rate_C_per_s: float | None = Field(None, ge=0, le=10)
    observer_gain: float | None = Field(None, ge=0, le=1)


class GainsPublic(BaseModel):
    paper: PaperGainsPublic
    model: ModelGainsPublic


class GainsUpdate(_In):
    model_config = ConfigDict(
        extra="forbid",
        allow_inf_nan=False,
        json_schema_extra={"examples": [{"paper": {"kp": 60}}, {"model": {"lead_s": 0.25}}]},
    )
    paper: PaperGainsUpdate | None = None
    model: ModelGainsUpdate | None = None


# -- trajectories -----------------------------------------------------------
class Preview(BaseModel):
    t_s: list[float]
    T_C: list[float]
    strain: list[float] | None = None


class TrajectoryPublic(BaseModel):
    id: int
    created_s: float
    name: str | None
    kind: str
    duration_s: float
    spec: dict[str, Any]
    preview: Preview
    warnings: list[str]


class TrajectoryPreview(BaseModel):
    name: str | None
    kind: str
    duration_s: float
    spec: dict[str, Any]
    preview: Preview
    warnings: list[str]


class RigPublic(BaseModel):
    name: str = Field(description="the rig's name, from its rig file")
    driver: str = Field(description="sim, serial or s626")
    source: str = Field(description="the rig file it came from, or built-in")
    device: str | None = Field(description="the board's port or the card's device")
    dry_run: bool = Field(description="the board holds every output off (a check before the first run)")
    wire_names: list[str]
    n_wires: int
    ambient_C: float
    max_temperature_C: float
    a2_per_s: float = Field(description="passive cooling: dT/dt = -a2 (T - T_amb)")
    period_ms: float
    tick_s: float
    quasi_static_C_per_s: float
    quasi_static_strain_per_s: float
    eps_L: float = Field(description="recoverable strain of the model wire")
    wire_length_mm: float
    wire_diameter_mm: float
    arc_radius_mm: float


class TrajectorySummary(BaseModel):
    """A stored trajectory without its spec and preview (those: GET /api/trajectories/{id})."""

    id: int
    created_s: float
    name: str | None
    kind: str
    duration_s: float


class TrajectoriesPublic(BaseModel):
    data: list[TrajectorySummary]
    count: int


# -- runs -----------------------------------------------------------------------
class RunCreate(_In):
    model_config = ConfigDict(
        extra="forbid",
        allow_inf_nan=False,
        json_schema_extra={"examples": [{"trajectory_id": 1, "controller": "paper", "seed": 0}]},
    )
    trajectory_id: int = Field(ge=1, le=MAX_ID)
    controller: Literal["paper", "model"] = "paper"
    gains: GainsUpdate | None = Field(None, description="for this run only; the rest as in force")
    seed: int | None = Field(None, ge=0, le=2**32 - 1, description="sim: start from a rig at rest with it")
    preheat: bool = Field(False, description="hold the first value until reached (+10 s), then start")


class RunLinks(BaseModel):
    csv: str
    h5: str


class RunPublic(BaseModel):
    id: int
    created_s: float
    trajectory_id: int
    controller: str
    state: Literal["queued", "running", "complete", "stopped", "tripped", "incomplete"]
    reason: str | None
    seed: int | None
    preheat: bool
    started_s: float | None
    ended_s: float | None
    progress: float = Field(description="fraction of the trajectory done, 0-1")
    duration_s: float
    metrics: list[dict[str, Any]] | None = Field(description="per wire, as `smalab simulate --json`")
    gains: dict[str, Any]
    purpose: Literal["run", "calibration_thermal"] = Field(description="a run, or a calibration job's run")
    calibration_version: int | None = Field(
        description="the rig calibration its controller's feed-forward used (null: the rig file's values)"
    )
    links: RunLinks


class RunsPublic(BaseModel):
    data: list[RunPublic]
    count: int


# -- health, safety, lease ------------------------------------------------------
class Lateness(BaseModel):
    p50: float
    p99: float
    p999: float
    max: float


class LoopHealth(BaseModel):
    rate_hz: float
    ticks: int
    late_ticks: int
    lateness_us: Lateness
    realtime: dict[str, bool]
    restarts: int
    pid: int | None = Field(None, description="the loop process's id")


class SafetyPublic(BaseModel):
    tripped: bool
    reason: str | None
    max_temperature_C: float
    duty_limit: float


class LeasePublic(BaseModel):
    holder: str
    expires_in_s: float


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
    viser_url: str | None = None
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


class ReplayRequest(_In):
    speed: float = Field(1.0, gt=0, le=100, description="times real time")


class WireDrawn(BaseModel):
    curvature_model_per_mm: float
    curvature_measured_per_mm: float | None
    T_C: float
    drawn_tip_mm: list[float] = Field(description="the centre of the tube's last ring, as drawn")


class ViewPublic(BaseModel):
    url: str | None
    updates: int
    replaying: int | None
    wires: list[WireDrawn]


# -- calibration ------------------------------------------------------------------
class ThermalCalibrationCreate(_In):
    """An open-loop identification plan (the paper's section 3.1, Fig. 11)."""

    model_config = ConfigDict(
        extra="forbid",
        allow_inf_nan=False,
        json_schema_extra={"examples": [{"widths_ms": [10, 30, 60, 120], "hold_s": 90, "cool_s": 60}]},
    )
    widths_ms: list[float] | None = Field(
        None, min_length=1, max_length=30, description="pulse widths to hold, ms; none: the default plan"
    )
    idle_s: float = Field(10.0, ge=1.0, le=600.0, description="outputs off before the first width, s")
    hold_s: float = Field(120.0, ge=10.0, le=1200.0, description="each width held this long, s")
    cool_s: float = Field(90.0, ge=10.0, le=1200.0, description="outputs off after each width, s")


class ConstitutiveCalibrationCreate(_In):
    run_id: int = Field(ge=1, le=MAX_ID, description="a finished run that heated the wire, with an encoder")


class CalibrationJobPublic(BaseModel):
    run_id: int
    state: Literal["queued", "running", "fitting", "done", "failed", "stopped", "tripped", "incomplete"]
    progress: float
    duration_s: float
    version: int | None = Field(description="the calibration it produced, once done")
    error: str | None
    segments: list[dict[str, Any]] = Field(description="the plan: width, x, on and off times")


class CalibrationPublic(BaseModel):
    version: int | None = Field(description="None: the rig file's own values")
    active: bool
    created_s: float | None
    parent_version: int | None
    thermal: dict[str, Any] | None
    constitutive: dict[str, Any] | None
    figures: dict[str, str] = Field(description="figure name -> URL of its PNG")


class CalibrationsPublic(BaseModel):
    active: int | None
    data: list[CalibrationPublic]
    count: int


class CalibrationActivate(_In):
    version: int | None = Field(
        ge=1, le=MAX_ID, description="a version, or null for the rig file's own values"
    )
