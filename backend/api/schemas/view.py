"""The 3D view and its replay of a run."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

from smalab.backend.api.schemas.base import _In


class ReplayRequest(_In):
    """Start a replay of the run, or move / pause / speed up the replay of it already going:
    what is left out is kept (a new replay starts at 0 s, playing, at 1x)."""

    model_config = ConfigDict(
        extra="forbid",
        allow_inf_nan=False,
        json_schema_extra={"examples": [{"speed": 5}, {"t_s": 42.5, "paused": True, "hold": True}]},
    )
    speed: float | None = Field(None, gt=0, le=100, strict=True, description="times real time")
    t_s: float | None = Field(
        None, ge=0, strict=True, description="the run time to show, s (0 to the run's end)"
    )
    paused: bool | None = Field(None, strict=True, description="hold at t_s (scrubbing) rather than play on")
    hold: bool | None = Field(
        None,
        strict=True,
        description="at the run's end keep its last frame (until moved or stopped), not go back to live",
    )


class ReplayState(BaseModel):
    run_id: int
    t_s: float = Field(description="the run time the view shows now, s")
    speed: float = Field(description="times real time")
    paused: bool
    end_s: float = Field(description="the run's last tick, s")
    hold: bool


class WireDrawn(BaseModel):
    curvature_model_per_mm: float
    curvature_measured_per_mm: float | None
    T_C: float
    drawn_tip_mm: list[float] = Field(description="the centre of the tube's last ring, as drawn")


class ColourScale(BaseModel):
    """How the wires are coloured by temperature: blue at cold_C, white half way, red at hot_C."""

    cold_C: float = Field(description="the rig's ambient, °C")
    hot_C: float


class JointDrawn(BaseModel):
    joint: int
    name: str
    wires: list[int] = Field(description="its wire pair, rig wire indices (a bends it toward + angles)")
    angle_deg: float | None = Field(
        description="the joint's angle as drawn, read back from the tube (null: no angle recorded)"
    )
    angle_ref_deg: float | None = Field(
        description="the reference angle drawn in the ghost (null: none, outside a joint run's plan)"
    )
    wire_T_C: list[float | None] = Field(description="the two wires' temperatures drawn, °C")
    wire_colours: list[list[int]] = Field(description="the two wires' colours (RGB) on the colour scale")


class CannulaDrawn(BaseModel):
    """A rig with [[joint]] sections: the cannula as the view last drew it (mm, in its plane;
    the base at the origin pointing along +x)."""

    joints: list[JointDrawn]
    tip_mm: list[float] = Field(description="the tip (x, y) as drawn: the centre of the tube's last ring, mm")
    tip_ref_mm: list[float] | None = Field(description="the ghost's tip as drawn, mm (null: no ghost)")
    tip_path_mm: list[list[float]] = Field(description="the tip's path drawn, oldest first, (x, y) mm")
    run_id: int | None = Field(description="live: the run of the row drawn (null: none, or a replay)")
    t_traj_s: float | None = Field(description="the trajectory's clock at the row drawn, s")
    t_s: float | None = Field(None, description="a replay: the run time of the row drawn, s (null: live)")


class ViewPublic(BaseModel):
    url: str | None = Field(description="where the view is served: a path on this server (/view/)")
    updates: int
    clients: int = Field(0, description="browsers connected to the view now")
    replaying: int | None = Field(description="the run being replayed (null: live telemetry)")
    replay: ReplayState | None = Field(None, description="where the replay is (null: live telemetry)")
    colour_scale: ColourScale
    wires: list[WireDrawn]
    cannula: CannulaDrawn | None = Field(None, description="the cannula drawn (null: a rig without joints)")
