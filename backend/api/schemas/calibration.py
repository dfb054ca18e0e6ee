"""Calibration: identification jobs, fits and their versions."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from smalab.backend.api.schemas.base import MAX_ID, _In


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
    run_id: int = Field(
        ge=1, le=MAX_ID, strict=True, description="a finished run that heated the wire, with an encoder"
    )


# -- the records a calibration version holds (backend/instrument/calibration.py writes them) ------
# Fitted numbers are null where the fit gave a non-finite value (an sd it could not estimate).
class _Record(BaseModel):
    """A stored record: extra fields (from a later version of the instrument) are kept as they are."""

    model_config = ConfigDict(extra="allow")


class PlannedSegmentPublic(_Record):
    """One width of the thermal plan (section 3.1)."""

    width_ms: float
    x_A2: float = Field(description="(width / period) I², A²")
    t_on_s: float = Field(description="on the trajectory's clock, s")
    t_off_s: float
    before_s: float = Field(description="the idle or cool-down before t_on, s")
    after_s: float = Field(description="the cool-down after t_off, s")


class ThermalModelPublic(_Record):
    """The thermal model of Eqs. 8, 11 and 12 as fitted (what the rig uses)."""

    a2_per_s: float = Field(description="inverse time constant (Eq. 8), 1/s")
    R_ohm: float
    a1_c1: float = Field(description="Eq. 12: a1(x) = c1 exp(-k1 x) + c2 exp(-k2 x), °C/J")
    a1_k1_per_A2: float
    a1_c2: float
    a1_k2_per_A2: float


class A1SdPublic(_Record):
    c1: float | None
    k1_per_A2: float | None
    c2: float | None
    k2_per_A2: float | None


class ThermalPointsPublic(_Record):
    """Per planned width (Fig. 12): its power, steady rise (Eq. 11) and a1 point."""

    x_A2: list[float | None]
    rise_C: list[float | None]
    rise_sd_C: list[float | None]
    a1: list[float | None] = Field(description="a1_i = a2 dT_ss_i / (R x_i), °C/J")
    a1_sd: list[float | None]


class SegmentFitPublic(_Record):
    """One open-loop segment's fit (Eq. 11 with the sensor's lag); *_sd are 1 sd."""

    x_A2: float | None
    ambient_C: float | None
    ambient_sd_C: float | None
    rise_C: float | None
    rise_sd_C: float | None
    a2_per_s: float | None
    a2_sd_per_s: float | None
    lag_s: float | None
    lag_sd_s: float | None
    onset_lead_s: float | None
    onset_lead_sd_s: float | None
    initial_excess_C: float | None
    initial_excess_sd_C: float | None
    cov_rise_a2: float | None
    residual_rms_C: float | None
    n_samples: int
    hold_s: float | None
    reached_steady: bool
    converged: bool
    message: str


class ThermalFitPublic(_Record):
    """A thermal identification (section 3.1, Eqs. 11-13) of one open-loop run."""

    source_run_id: int
    params: ThermalModelPublic
    a2_sd_per_s: float | None
    lag_s: float | None = Field(description="the sensor's first-order lag, s")
    lag_sd_s: float | None
    ambient_C: float | None
    ambient_sd_C: float | None
    ambient_offset_C: float | None = Field(description="fitted minus configured ambient, °C")
    eq13_slope_A2_per_C: float | None = Field(description="the feed-forward's line (Eq. 13): its chord")
    eq13_intercept_A2: float | None
    eq13_range_C: list[float] = Field(description="the operating range the chord spans, °C")
    eq13_fit_slope_A2_per_C: float | None = Field(description="the least-squares line through the points")
    eq13_slope_sd_A2_per_C: float | None
    eq13_fit_intercept_A2: float | None
    eq13_intercept_sd_A2: float | None
    a1_form: Literal["two_exp", "one_exp", "constant"]
    a1_reason: str
    a1_sd: A1SdPublic
    a2_consistent: bool = Field(description="the segments' a2 values agree within their sds")
    points: ThermalPointsPublic
    segments: list[SegmentFitPublic]


class ParamEstimatePublic(_Record):
    value: float | None
    sd: float | None = Field(description="1 sd; 0 when fixed")
    fitted: bool
    note: str


class LawFitPublic(_Record):
    residual_rms: float | None = Field(description="strain, 1")
    aic: float | None
    params: dict[str, ParamEstimatePublic]


class WireModelPublic(_Record):
    """The wire's constitutive and geometric parameters (Table 1) with the fitted values."""

    E_A_MPa: float
    E_M_MPa: float
    C_A_MPa_per_C: float
    A_s_C: float
    A_f_C: float
    M_f_C: float
    eps_L: float
    sigma0_MPa: float
    d_cm: float
    r0_cm: float
    length_cm: float
    law: Literal["tanaka", "liang_rogers"]


class CoolingFitPublic(_Record):
    """M_s, M_f and C_M from the run's cooling branch under load (docs/calibration.md §2a)."""

    fitted: bool
    reason: str = Field(description="why not fitted (no load, no M_s in the data); empty when fitted")
    residual_rms: float | None = Field(description="strain, 1")
    n_samples: int
    params: dict[str, ParamEstimatePublic]


class ConstitutiveFitPublic(_Record):
    """Tanaka and Liang-Rogers fitted to one heating run (Fig. 7); the better one is used."""

    source_run_id: int
    better: Literal["tanaka", "liang_rogers"] = Field(description="the lower AIC")
    delta_aic: float | None = Field(description="AIC(worse) - AIC(better); > 10: decisive")
    summary: str
    tanaka: LawFitPublic
    liang_rogers: LawFitPublic
    wire: WireModelPublic
    sd: dict[str, float | None] = Field(description="1 sd of each fitted parameter of the better law")
    cooling: CoolingFitPublic | None = Field(
        None, description="from the run's cooling branch, if it has one from austenite; null if not"
    )


class CalibrationJobPublic(BaseModel):
    run_id: int
    state: Literal["queued", "running", "fitting", "done", "failed", "stopped", "tripped", "incomplete"]
    progress: float
    duration_s: float
    version: int | None = Field(description="the calibration it produced, once done")
    error: str | None
    segments: list[PlannedSegmentPublic] = Field(description="the plan: width, x, on and off times")


class CalibrationPublic(BaseModel):
    version: int | None = Field(description="None: the rig file's own values")
    active: bool
    created_s: float | None
    parent_version: int | None
    thermal: ThermalFitPublic | None
    constitutive: ConstitutiveFitPublic | None
    figures: dict[str, str] = Field(description="figure name -> URL of its PNG")


class CalibrationsPublic(BaseModel):
    active: int | None
    data: list[CalibrationPublic]
    count: int


class CalibrationActivate(_In):
    version: int | None = Field(
        ge=1, le=MAX_ID, description="a version, or null for the rig file's own values"
    )
