"""Joint-angle trajectories: today's JSON conventions (backend/trajectories.py) with
`"variable": "angle_deg"` and a `"joint"` index, one joint or a `{"joints": [...]}` list.

    {"kind": "steps", "variable": "angle_deg", "joint": 0,
     "steps": [{"angle_deg": 20, "hold_s": 60}, {"angle_deg": -10, "hold_s": 90}]}
    {"kind": "polynomial", "variable": "angle_deg", "joint": 1,
     "coefficients": [0, 0.5], "duration_s": 40, "sample_s": 2}
    {"kind": "table", "variable": "angle_deg", "joint": 0, "t_s": [0, 30], "values": [0, 15]}

Sampled as today's are: a zero-order hold of samples every `sample_s` (steps:
each step from its start). Angles in degrees, positive toward the joint's
wire a (its first wire), times in s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError, model_validator

from smalab.backend.trajectories import (
    MAX_POLY_DEGREE,
    MAX_SAMPLES,
    TrajectoryError,
    describe_validation_error,
)

Array = NDArray[np.float64]
MAX_JOINTS = 4


class _Strict(BaseModel):
    """Strict: a number is a number (`true` or `"5"` for an angle or a time is refused), as in
    a temperature trajectory (`trajectories.StrictSpec`)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True, strict=True)


class AngleStep(_Strict):
    angle_deg: float = Field(description="Joint angle setpoint, deg")
    hold_s: float = Field(gt=0, description="How long it is held, s")


class AngleSteps(_Strict):
    kind: Literal["steps"]
    variable: Literal["angle_deg"]
    joint: int = Field(default=0, ge=0, lt=MAX_JOINTS)
    name: str | None = Field(default=None, max_length=200)
    steps: list[AngleStep] = Field(min_length=1, max_length=10_000)


class AnglePolynomial(_Strict):
    kind: Literal["polynomial"]
    variable: Literal["angle_deg"]
    joint: int = Field(default=0, ge=0, lt=MAX_JOINTS)
    name: str | None = Field(default=None, max_length=200)
    coefficients: list[float] = Field(min_length=1, max_length=MAX_POLY_DEGREE + 1, description="deg, t in s")
    duration_s: float = Field(gt=0)
    sample_s: float = Field(default=2.0, gt=0)


class AngleTable(_Strict):
    kind: Literal["table"]
    variable: Literal["angle_deg"]
    joint: int = Field(default=0, ge=0, lt=MAX_JOINTS)
    name: str | None = Field(default=None, max_length=200)
    t_s: list[float] = Field(min_length=1, max_length=MAX_SAMPLES)
    values: list[float] = Field(min_length=1, max_length=MAX_SAMPLES)
    sample_s: float = Field(default=2.0, gt=0)

    @model_validator(mode="after")
    def _shape(self) -> AngleTable:
        if len(self.t_s) != len(self.values):
            raise ValueError(f"t_s has {len(self.t_s)} values and values {len(self.values)}")
        if self.t_s[0] != 0.0 or any(b <= a for a, b in zip(self.t_s, self.t_s[1:], strict=False)):
            raise ValueError("t_s must start at 0 and increase")
        return self


AngleTrajectory = Annotated[AngleSteps | AnglePolynomial | AngleTable, Field(discriminator="kind")]


class JointsTrajectory(_Strict):
    joints: list[AngleTrajectory] = Field(min_length=1, max_length=MAX_JOINTS)

    @model_validator(mode="after")
    def _distinct(self) -> JointsTrajectory:
        idx = [j.joint for j in self.joints]
        if len(set(idx)) != len(idx):
            raise ValueError(f"each joint once: got joints {idx}")
        return self


_ONE: TypeAdapter[AngleTrajectory] = TypeAdapter(AngleTrajectory)


def parse_angle_json(data: object) -> list[AngleSteps | AnglePolynomial | AngleTable]:
    """One joint's trajectory or a {"joints": [...]} list, validated (TrajectoryError in words)."""
    try:
        if isinstance(data, dict) and "joints" in data:
            return list(JointsTrajectory.model_validate(data).joints)
        return [_ONE.validate_python(data)]
    except ValidationError as exc:
        raise TrajectoryError(describe_validation_error(exc)) from None


@dataclass(frozen=True)
class SampledAngle:
    """A zero-order-hold angle reference: angle_deg[i] from t_s[i] until t_s[i + 1]."""

    joint: int
    kind: str
    t_s: Array
    angle_deg: Array
    duration_s: float

    def at(self, t: float) -> float:
        i = int(np.searchsorted(self.t_s, t + 1e-9, side="right")) - 1
        return float(self.angle_deg[min(max(i, 0), len(self.angle_deg) - 1)])


def sample_angle(traj: AngleSteps | AnglePolynomial | AngleTable) -> SampledAngle:
    """The trajectory as its zero-order-hold samples (steps: one sample per step)."""
    if isinstance(traj, AngleSteps):
        holds = np.array([s.hold_s for s in traj.steps])
        t = np.concatenate([[0.0], np.cumsum(holds)[:-1]])
        return SampledAngle(
            traj.joint, "steps", t, np.array([s.angle_deg for s in traj.steps]), float(holds.sum())
        )
    if isinstance(traj, AnglePolynomial):
        duration = traj.duration_s
        count = math.ceil(duration / traj.sample_s - 1e-9)
        if count > MAX_SAMPLES:
            raise TrajectoryError(
                f"{duration} s every {traj.sample_s} s is {count} samples; the limit is {MAX_SAMPLES}"
            )
        t = np.arange(max(count, 1)) * traj.sample_s
        values = np.polynomial.polynomial.polyval(t, traj.coefficients)
    else:
        duration = traj.t_s[-1] if len(traj.t_s) > 1 else traj.sample_s
        t = np.arange(max(math.ceil(duration / traj.sample_s - 1e-9), 1)) * traj.sample_s
        values = np.interp(t, traj.t_s, traj.values)
    if not np.all(np.isfinite(values)):
        bad = int(np.flatnonzero(~np.isfinite(values))[0])
        raise TrajectoryError(f"at t = {t[bad]:.1f} s the angle is not a finite number")
    return SampledAngle(
        traj.joint, traj.kind, np.asarray(t, dtype=np.float64), np.asarray(values), float(duration)
    )
