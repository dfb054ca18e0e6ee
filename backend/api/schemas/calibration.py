"""Calibration: identification jobs, fits and their versions."""

from __future__ import annotations

from typing import Any, Literal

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
