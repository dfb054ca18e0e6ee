"""Runs: the body that creates one (one program per wire, or the shorthand) and the run record."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, StringConstraints, model_validator

from smalab.backend.api.schemas.base import MAX_ID, _In
from smalab.backend.api.schemas.gains import GainsUpdate
from smalab.backend.api.schemas.joints import JointRunCreate


class WireProgramCreate(_In):
    """One wire's program: a trajectory (null: held off), its controller, its gains."""

    wire: int = Field(ge=0, le=63, strict=True)  # `true` is not wire 1
    trajectory_id: int | None = Field(
        None, ge=1, le=MAX_ID, strict=True, description="null: the wire is held off"
    )
    controller: Literal["paper", "model", "planned"] = "paper"
    gains: GainsUpdate | None = Field(None, description="this wire's, over the run's")


Text = Annotated[str, StringConstraints(max_length=200)]
Tag = Annotated[str, StringConstraints(min_length=1, max_length=64, strip_whitespace=True)]


class RunMetadata(_In):
    """What a run is tied to. At creation: the fields given. In a PATCH: a JSON merge patch
    (RFC 7396): a field given replaces the stored one, null removes it, `extra` merges key by
    key, `tags` is replaced whole. At most 16 KiB of JSON in all (422 beyond)."""

    sample: Text | None = Field(None, description="the sample's name or id")
    wire_id: Text | None = Field(None, description="the wire's own id (spool, batch, piece)")
    load: Text | None = Field(None, description="the load, with its unit: '150 MPa', '2.0 N dead weight'")
    operator: Text | None = Field(None, description="who ran it")
    notes: str | None = Field(None, max_length=10_000, description="free text")
    tags: list[Tag] | None = Field(None, max_length=32, description="labels to search by (?tag=)")
    extra: dict[str, Any] | None = Field(None, description="any other keys, JSON")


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
    trajectory_id: int | None = Field(
        None, ge=1, le=MAX_ID, strict=True, description="the shorthand: on every wire"
    )
    wires: list[WireProgramCreate] | None = Field(None, min_length=1, max_length=64)
    joints: JointRunCreate | None = Field(
        None, description="a joint run: a joint-angle trajectory the planner turns into the wires' programs"
    )
    controller: Literal["paper", "model", "planned"] = Field(
        "paper",
        description="planned: a heating plan for the whole trajectory is made first (the run is "
        "`planning` meanwhile, seconds of CPU), then followed with feedback (docs/tuning.md)",
    )
    gains: GainsUpdate | None = Field(None, description="for this run only; the rest as in force")
    seed: int | None = Field(
        None, ge=0, le=2**32 - 1, strict=True, description="sim: start from a rig at rest with it"
    )
    preheat: bool = Field(
        False, strict=True, description="hold the first value until reached (+10 s), then start"
    )  # `"yes"` and `1` are not true: a 422 naming the field
    metadata: RunMetadata | None = Field(None, description="over the server's defaults (serve --meta)")

    @model_validator(mode="after")
    def _one_form(self) -> RunCreate:
        given = [f for f in ("trajectory_id", "wires", "joints") if getattr(self, f) is not None]
        if len(given) != 1:
            raise ValueError(
                "give one of trajectory_id (every wire), wires (one program per wire) or joints (a joint run)"
            )
        if self.joints is not None and self.controller == "planned":
            raise ValueError(
                "a joint run's programs are followed by the paper or model controller, not planned"
            )
        if self.joints is not None and self.preheat:
            raise ValueError("a joint run's plan preheats its wires itself: preheat is for the other forms")
        return self


class WirePublic(BaseModel):
    wire: int
    trajectory_id: int | None = Field(description="null: held off, or the run's own plan")
    controller: str = Field(description="paper, model, planned, or off (held off)")
    kind: str | None = Field(description="the trajectory's kind; off when held off")
    duration_s: float
    trajectory: dict[str, Any] | None = Field(description="the run's own copy of its trajectory")
    gains: dict[str, Any] | None = Field(description="this wire's own start gains (null: the run's)")


class HeatingPlanPublic(BaseModel):
    """A run's heating plans: while `planning`, since when and about how long (s); once made,
    per wire (null: not planned) what each was made from and what it predicts."""

    phase: Literal["planning", "made", "given up"]
    started_s: float | None = Field(None, description="planning: when it began, s since the epoch")
    estimate_s: float | None = Field(None, description="planning: about how long it takes in all, s")
    elapsed_s: float | None = Field(None, description="planning: how long it has taken so far, s")
    planning_s: float | None = Field(None, description="made: how long it took, s")
    wires: list[dict[str, Any] | None] | None = Field(
        None,
        description="made: per wire, the plan's period_ms, calibration_version (null: the rig file's "
        "model), thermal model, predicted_rms_C (the plan's own figure) and planning_s; a step "
        "sequence's `plan` says it is left to the model controller",
    )


class RunLinks(BaseModel):
    csv: str
    h5: str
    nc: str = Field(description="netCDF-4 (the xarray Dataset of smalab.load_run)")


class RunPublic(BaseModel):
    id: int
    created_s: float
    trajectory_id: int | None = Field(description="the first programmed wire's (null: a plan)")
    controller: str
    state: Literal["queued", "planning", "running", "complete", "stopped", "tripped", "incomplete"] = Field(
        description="planning: its `planned` wires' heating plans are being made (see `plan`), then it runs"
    )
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
    uuid: str = Field(description="unique across storage folders (the id is unique only in one)")
    start_time: str | None = Field(description="when it started, ISO-8601 with the UTC offset")
    versions: dict[str, Any] | None = Field(
        description="what recorded it: smalab, numpy, scipy, h5py, hdf5, python, git_commit, git_dirty"
    )
    metadata: dict[str, Any] = Field(description="sample, wire_id, load, operator, notes, tags, extra")
    links: RunLinks
    joint_run: dict[str, Any] | None = Field(
        None, description="a joint run's trajectory, switch rule, pairs, thresholds and plan (null: not one)"
    )
    plan: HeatingPlanPublic | None = Field(
        None, description="the `planned` controller's heating plans (null: none)"
    )


class RunsPublic(BaseModel):
    data: list[RunPublic]
    count: int


class RunEventsPublic(BaseModel):
    """A run's events as its file holds them (kind, tick, t_s, wall_s, then the kind's fields),
    each with `run_t_s`, its time from the run's start, s."""

    data: list[dict[str, Any]]
    count: int


class RunStressPublic(BaseModel):
    """A run's force sensing from its file (the panel's stress plot of a stored run): per PWM
    period (and at the run's last tick), the run time and each wire's stress and 1 sd (period
    means, Eq. 3); null where not sensed (outside the transformation, or no encoder)."""

    t_s: list[float] = Field(
        description="run time of each period's first tick and of the run's last, s (the CSV's t_s)"
    )
    stress_MPa: list[list[float | None]] = Field(description="per wire, per period, MPa")
    stress_sd_MPa: list[list[float | None]] = Field(description="per wire, per period: 1 sd, MPa")


class NoteCreate(_In):
    """An operator's note at a run time of a run (kept with its events, in its file)."""

    t_s: float = Field(
        ge=0, strict=True, description="run time the note is at, s from the run's start (within the run)"
    )
    text: str = Field(min_length=1, max_length=2000, description="the note")


class NotePublic(BaseModel):
    """The note as stored: an event of kind "note" (tick and rig time t_s it is at, the wall
    clock it was written at), with its run time."""

    kind: Literal["note"]
    tick: int
    t_s: float = Field(description="rig time, s")
    wall_s: float = Field(description="wall clock it was written at, s since the epoch")
    run_t_s: float = Field(description="its time from the run's start, s")
    text: str


class QueuePublic(BaseModel):
    """The queued runs, in the order they will start: the first starts when the rig is free."""

    data: list[RunPublic]
    count: int
    running: int | None = Field(description="the run the queue waits behind (null: none running)")
