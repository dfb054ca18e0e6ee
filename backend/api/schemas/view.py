"""The 3D view and its replay of a run."""

from __future__ import annotations

from pydantic import BaseModel, Field

from smalab.backend.api.schemas.base import _In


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
