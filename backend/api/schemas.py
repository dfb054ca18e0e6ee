"""Request and response models, named by their role (Create / Update / Public).

Every request model refuses unknown fields and non-finite numbers; lists come
wrapped as {data, count}.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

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


class _StrictIn(_In):
    """Numbers only: no `true` or `"5"` taken as a number (a gain is never coerced)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, strict=True)


class PaperGainsUpdate(_StrictIn):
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


class ModelGainsUpdate(_StrictIn):
    lead_s: float | None = Field(None, ge=0, le=5)
    ki_per_s: float | None = Field(None, ge=0, le=10)
    integral_max_C: float | None = Field(None, ge=0, le=10)
    integral_enable_C: float | None = Field(None, ge=0, le=10)
    max_rate_C_per_s: float | None = Field(None, ge=0, le=10)
    observer_gain: float | None = Field(None, ge=0, le=1)


class AppliedGainsPublic(BaseModel):
    paper: PaperGainsPublic
    model: ModelGainsPublic


class GainsPublic(BaseModel):
    """paper, model: the gains requested (every accepted change merged in); applied:
    what the loop last reported in force (they differ until the next PWM period)."""

    paper: PaperGainsPublic
    model: ModelGainsPublic
    applied: AppliedGainsPublic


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
class WireProgramCreate(_In):
    """One wire's program: a trajectory (null: held off), its controller, its gains."""

    wire: int = Field(ge=0, le=63)
    trajectory_id: int | None = Field(None, ge=1, le=MAX_ID, description="null: the wire is held off")
    controller: Literal["paper", "model"] = "paper"
    gains: GainsUpdate | None = Field(None, description="this wire's, over the run's")


class RunCreate(_In):
    """Either trajectory_id (and controller) for every wire, or one program per wire in `wires`."""

    model_config = ConfigDict(
        extra="forbid",
        allow_inf_nan=False,
        json_schema_extra={
            "examples": [
                {"trajectory_id": 1, "controller": "paper", "seed": 0},
                {"wires": [{"wire": 0, "trajectory_id": 3, "controller": "model"},
                           {"wire": 1, "trajectory_id": 4, "controller": "paper"}]},
            ]
        },
    )  # fmt: skip
    trajectory_id: int | None = Field(None, ge=1, le=MAX_ID, description="the shorthand: on every wire")
    wires: list[WireProgramCreate] | None = Field(None, min_length=1, max_length=64)
    controller: Literal["paper", "model"] = "paper"
    gains: GainsUpdate | None = Field(None, description="for this run only; the rest as in force")
    seed: int | None = Field(None, ge=0, le=2**32 - 1, description="sim: start from a rig at rest with it")
    preheat: bool = Field(False, description="hold the first value until reached (+10 s), then start")

    @model_validator(mode="after")
    def _one_form(self) -> RunCreate:
        if (self.trajectory_id is None) == (self.wires is None):
            raise ValueError("give either trajectory_id (every wire) or wires (one program per wire)")
        return self


class WirePublic(BaseModel):
    wire: int
    trajectory_id: int | None = Field(description="null: held off, or the run's own plan")
    controller: str = Field(description="paper, model, or off (held off)")
    kind: str | None = Field(description="the trajectory's kind; off when held off")
    duration_s: float
    trajectory: dict[str, Any] | None = Field(description="the run's own copy of its trajectory")
    gains: dict[str, Any] | None = Field(description="this wire's own start gains (null: the run's)")


class RunLinks(BaseModel):
    csv: str
    h5: str


class RunPublic(BaseModel):
    id: int
    created_s: float
    trajectory_id: int | None = Field(description="the first programmed wire's (null: a plan)")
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
    wires: list[WirePublic] = Field(description="each wire's program")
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
    url: str | None = Field(description="where the view is served: a path on this server (/view/)")
    updates: int
    clients: int = Field(0, description="browsers connected to the view now")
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
