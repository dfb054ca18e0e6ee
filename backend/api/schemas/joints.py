"""Joint runs on a rig with [[joint]] sections: the plan asked for, and the plan (docs/joints.md)."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, Field, model_validator

from smalab.backend.api.schemas.base import MAX_ID, _In

MAX_WAYPOINTS = 200


class TipPath(_In):
    """A tip path (kinematics.joint_tables): the tip's planar waypoints, solved for the joints'
    angles by least-squares IK within their ranges; each joint's angles then a table."""

    waypoints_mm: list[tuple[float, float]] = Field(
        min_length=2, max_length=MAX_WAYPOINTS, description="(x, y) of the tip, mm; the base points along +x"
    )
    t_s: list[float] = Field(
        min_length=2, max_length=MAX_WAYPOINTS, description="each waypoint's time, s, from 0, increasing"
    )
    sample_s: float = Field(1.0, gt=0.0, le=60.0, description="the angle tables' sample step, s")

    @model_validator(mode="after")
    def _times(self) -> TipPath:
        if len(self.t_s) != len(self.waypoints_mm):
            n = len(self.waypoints_mm)
            raise ValueError(f"{n} waypoints need {n} times (t_s), got {len(self.t_s)}")
        if self.t_s[0] != 0.0 or any(not b > a for a, b in zip(self.t_s, self.t_s[1:], strict=False)):
            raise ValueError("the waypoints' times start at 0 s and increase")
        return self


class JointRunCreate(_In):
    """A joint-angle trajectory (inline, a stored one by id, or a tip path) and the switch rule."""

    trajectory: dict[str, Any] | None = Field(
        None, description='{"variable": "angle_deg", "joint": k, ...} or {"joints": [...]}'
    )
    trajectory_id: int | None = Field(
        None, ge=1, le=MAX_ID, strict=True, description="a stored angle trajectory"
    )
    tip_path: TipPath | None = Field(None, description="a tip path instead of joint angles")
    rule: Literal["paper", "early"] = Field(
        "paper", description="paper: hand over below M_f; early: below early_C (beyond the paper)"
    )
    early_C: float | None = Field(None, ge=0.0, le=100.0, description="the early switch's threshold, °C")
    stretch: bool = Field(
        False, strict=True, description="accept the planner's nearest, time-stretched version"
    )

    @model_validator(mode="after")
    def _one(self) -> JointRunCreate:
        given = [f for f in ("trajectory", "trajectory_id", "tip_path") if getattr(self, f) is not None]
        if len(given) != 1:
            raise ValueError(
                "give one of trajectory (inline), trajectory_id (a stored angle trajectory) or tip_path"
            )
        return self


class PlanSwitch(BaseModel):
    t_s: float
    to_wire: int = Field(description="the rig wire heated from then on")


class PlanWait(BaseModel):
    start_s: float
    end_s: float
    reason: str
    wires: list[int] = Field(default_factory=list, description="the rig wire(s) the wait is for")


class PlanStart(BaseModel):
    """The measured state a joint run was planned from at its start (docs/joints.md)."""

    T_C: list[float] = Field(description="each wire's (a, b) temperature, °C")
    angle_deg: float = Field(description="the joint's angle, deg")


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
    start: PlanStart | None = Field(
        None, description="the measured state planned from; null: both wires at the room's temperature, 0°"
    )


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
