"""Trajectories and the rig they run on."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, Field

from smalab.backend.api.schemas.joints import AnglePreview, RigJoint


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
    joints: list[AnglePreview] | None = Field(
        None, description="a joint-angle trajectory's angles per joint (its preview's T_C is then empty)"
    )


class TrajectoryPreview(BaseModel):
    name: str | None
    kind: str
    duration_s: float
    spec: dict[str, Any]
    preview: Preview
    warnings: list[str]
    joints: list[AnglePreview] | None = Field(None, description="a joint-angle trajectory's angles per joint")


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
    joints: list[RigJoint] = Field(
        default_factory=list, description="the rig's joints ([[joint]]); none: single wires"
    )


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
