"""The controllers' gains: requested, applied, and the change a PATCH /api/gains sends."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field, model_validator

from smalab.backend.api.schemas.base import _In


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
    kick_gain: float
    kick_window_s: float
    kick_max_step_C: float


class ModelGainsUpdate(_StrictIn):
    lead_s: float | None = Field(None, ge=0, le=5)
    ki_per_s: float | None = Field(None, ge=0, le=10)
    integral_max_C: float | None = Field(None, ge=0, le=10)
    integral_enable_C: float | None = Field(None, ge=0, le=10)
    max_rate_C_per_s: float | None = Field(None, ge=0, le=10)
    observer_gain: float | None = Field(None, ge=0, le=1)
    kick_gain: float | None = Field(None, ge=0, le=2)
    kick_window_s: float | None = Field(None, ge=0, le=2)
    kick_max_step_C: float | None = Field(None, ge=0, le=10)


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
    planned: dict[str, Any] | None = Field(
        None,
        description="refused (422): the planned controller's own gains are fixed for a run, its heating "
        "plan made with them before it starts; the model gains are what it does off the plan",
    )

    @model_validator(mode="after")
    def _no_planned(self) -> GainsUpdate:
        if self.planned is not None:
            raise ValueError(
                "the planned controller's own gains (feedback_gain, ki_per_s, observer_gain, capture_band_C, "
                "...) are fixed for a run: its heating plan is made with them before it starts. Change the "
                "model gains instead: the planned controller uses them off its plan"
            )
        return self


class GainsPatch(GainsUpdate):
    """PATCH /api/gains: a change for every wire, or (`wire`) for one wire's program during a run."""

    model_config = ConfigDict(
        extra="forbid",
        allow_inf_nan=False,
        json_schema_extra={"examples": [{"paper": {"kp": 60}}, {"wire": 1, "model": {"lead_s": 0.25}}]},
    )
    wire: int | None = Field(
        None,
        ge=0,
        le=63,
        strict=True,  # `true` is not wire 1
        description="only this wire's program in the running run; null: every wire",
    )
