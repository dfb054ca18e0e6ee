"""Joint runs on a rig with [[joint]] sections: the plan asked for, and the plan (docs/joints.md)."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, Field, model_validator

from smalab.backend.api.schemas.base import MAX_ID, _In


class JointRunCreate(_In):
    """A joint-angle trajectory (inline, or a stored one by id) and the switch rule."""

    trajectory: dict[str, Any] | None = Field(
        None, description='{"variable": "angle_deg", "joint": k, ...} or {"joints": [...]}'
    )
    trajectory_id: int | None = Field(
        None, ge=1, le=MAX_ID, strict=True, description="a stored angle trajectory"
    )
    rule: Literal["paper", "early"] = Field(
        "paper", description="paper: hand over below M_f; early: below early_C (beyond the paper)"
    )
    early_C: float | None = Field(None, ge=0.0, le=100.0, description="the early switch's threshold, °C")
    stretch: bool = Field(False, description="accept the planner's nearest, time-stretched version")

    @model_validator(mode="after")
    def _one(self) -> JointRunCreate:
        if (self.trajectory is None) == (self.trajectory_id is None):
            raise ValueError("give either trajectory (inline) or trajectory_id (a stored angle trajectory)")
        return self


class PlanSwitch(BaseModel):
    t_s: float
    to_wire: int = Field(description="the rig wire heated from then on")


class PlanWait(BaseModel):
    start_s: float
    end_s: float
    reason: str


class JointPlanPublic(BaseModel):
    """One joint's plan: one value per PWM period from t_s[0] = 0."""

    joint: int
    name: str
    wires: list[int] = Field(description="(a, b): rig wire indices; a bends the joint toward + angles")
    min_switches: int = Field(description="the fewest switches: the reference's reversals")
    switches: list[PlanSwitch]
    waits: list[PlanWait] = Field(description="cooling waits and preheats, with their reasons")
    execution_s: float
    stretched_s: float = Field(description="how much longer than the trajectory (held at reversals), s")
    warnings: list[str]
    peak_C: list[float | None]
    t_s: list[float]
    clock_s: list[float] = Field(description="the trajectory's own time at each plan time")
    angle_ref_deg: list[float | None]
    angle_plan_deg: list[float | None] = Field(description="what the planner's model predicts the joint does")
    T_ref_C: list[list[float | None]] = Field(description="each wire's (a, b) program; null: off")


class PlanPublic(BaseModel):
    joints: list[JointPlanPublic]
    execution_s: float
    period_ms: float


class AnglePreview(BaseModel):
    joint: int
    t_s: list[float]
    angle_deg: list[float]


class RigJoint(BaseModel):
    """One of the rig's joints ([[joint]], base to tip)."""

    joint: int
    name: str
    wires: list[int] = Field(description="(a, b): rig wire indices; a bends the joint toward + angles")
    segment_mm: float = Field(description="the straight tube after the joint, mm")
    bend_mm: float = Field(description="the bending section (the wires' length), mm")
    range_deg: list[float]
    sensor: str = Field(description="encoder or camera")
