"""Autotuning: a search of a controller's gains on the batch simulator, as a job with progress.

POST /api/tune starts it (one at a time), GET /api/tune/jobs lists the kept jobs
(newest first), GET /api/tune/jobs/{id} follows it
(progress, time left, best-so-far, and when done the result: the found and
the current gains' predicted figures, median and worst over the plant draws,
on the searched and the held-out trajectories), POST .../stop ends it early
with the best so far. The result is saved as a gains preset
(GET /api/tune/presets); apply it with PATCH /api/gains, or dry-run it on the
sim with a run. The request and reply models live here, beside the router.
"""

from __future__ import annotations

import weakref
from dataclasses import replace
from typing import Any, Literal

from fastapi import APIRouter, Depends, Query
from fastapi import Path as PathParam
from pydantic import BaseModel, ConfigDict, Field, StrictInt

from smalab.backend.api.deps import InstrumentDep, may_change, trajectory_row
from smalab.backend.errors import Invalid
from smalab.backend.instrument import Instrument
from smalab.backend.instrument.tuning import MAX_JOBS_KEPT, TuningJobs
from smalab.backend.trajectories import Sampled, TrajectoryError, check_duration, parse_json, sample

router = APIRouter(tags=["tune"])
MAX_ID = 2**53 - 1
_JOBS: weakref.WeakKeyDictionary[Instrument, TuningJobs] = weakref.WeakKeyDictionary()


def jobs_for(inst: Instrument) -> TuningJobs:
    found = _JOBS.get(inst)
    if found is None:
        found = _JOBS[inst] = TuningJobs(inst.storage)
    return found


class TuneCreate(BaseModel):
    """Trajectories by stored id and/or inline (the trajectory JSON format); at least one to search on."""

    model_config = ConfigDict(
        extra="forbid",
        allow_inf_nan=False,
        json_schema_extra={"examples": [{"trajectory_ids": [1], "controller": "paper", "budget": 200}]},
    )
    trajectory_ids: list[StrictInt] = Field(default_factory=list, max_length=20)
    trajectories: list[dict[str, Any]] = Field(default_factory=list, max_length=20)
    holdout_ids: list[StrictInt] = Field(default_factory=list, max_length=20)
    holdout: list[dict[str, Any]] = Field(default_factory=list, max_length=20)
    controller: Literal["paper", "model"] = "paper"
    objective: Literal["rms", "rms+energy", "max"] = "rms"
    budget: int = Field(200, ge=1, le=20_000, strict=True, description="candidate gain sets")
    robust: int = Field(
        1, ge=1, le=32, strict=True, description="plant draws from the active calibration's uncertainty"
    )
    seed: int = Field(0, ge=0, le=2**31 - 1, strict=True)


class TuneFiguresPublic(BaseModel):
    median_C: float
    worst_C: float
    per_trajectory: list[dict[str, Any]]


class TuneJobPublic(BaseModel):
    id: int
    state: Literal["queued", "running", "done", "failed", "stopped"]
    controller: str
    objective: str
    budget: int
    robust: int
    evaluations: int
    progress: float = Field(description="evaluations / budget, 0..1")
    eta_s: float | None = Field(description="time left, s, from the rate so far")
    best: float | None = Field(description="the best objective so far")
    best_so_far: list[list[float]] = Field(description="[evaluations, best objective] after each generation")
    error: str | None
    result: dict[str, Any] | None = Field(description="backend.tuning.TuneResult, when done or stopped")
    preset: str | None = Field(description="the saved gains preset's name")


def _refs(inst: Instrument, ids: list[int], inline: list[dict[str, Any]], what: str) -> tuple[Sampled, ...]:
    out: list[Sampled] = []
    for tid in ids:
        if not 1 <= tid <= MAX_ID:
            raise Invalid(f"{what}: trajectory id {tid} is out of range")
        row = trajectory_row(inst, tid)
        ref = sample(parse_json(row.spec), inst.limits)
        out.append(replace(ref, name=ref.name or row.name or f"trajectory {tid}"))
    for i, data in enumerate(inline):
        try:
            traj = parse_json(data)
            check_duration(traj, inst.settings.max_trajectory_s)  # as an upload is checked
            out.append(sample(traj, inst.limits))
        except TrajectoryError as exc:
            raise Invalid(f"{what}[{i}]: {exc}") from None
    return tuple(out)


@router.post("/api/tune", response_model=TuneJobPublic, status_code=202, dependencies=[Depends(may_change)])
def post_tune(body: TuneCreate, inst: InstrumentDep) -> TuneJobPublic:
    """Start a search of the gains on the simulated model of this rig (its active calibration)."""
    train = _refs(inst, body.trajectory_ids, body.trajectories, "trajectories")
    hold = _refs(inst, body.holdout_ids, body.holdout, "holdout")
    if not train:
        raise Invalid("give at least one trajectory to tune on (trajectory_ids or trajectories)")
    if any(r.open_loop_width_ms is not None for r in (*train, *hold)):
        raise Invalid("open-loop trajectories have no gains to tune")
    plant, version = inst.plant, inst.calibration_version
    record = inst.calibrations.get(version) if version is not None else None
    try:
        job = jobs_for(inst).start(
            trajectories=train,
            holdout=hold,
            controller=body.controller,
            objective=body.objective,
            budget=body.budget,
            robust=body.robust,
            seed=body.seed,
            rig=inst.rig,
            model_wire=inst.model_wire,
            plant=plant,
            calibration=(record or {}).get("thermal"),
            calibration_version=version if record is not None else None,
            current=(inst.paper_gains, inst.model_gains),
        )
    except ValueError as exc:
        raise Invalid(str(exc)) from None
    return TuneJobPublic(**job.public())


JobId = PathParam(ge=1, le=MAX_ID)


@router.get("/api/tune/jobs", response_model=list[TuneJobPublic])
def list_tune_jobs(
    inst: InstrumentDep,
    limit: int = Query(MAX_JOBS_KEPT, ge=1, le=MAX_JOBS_KEPT, description="at most this many, newest first"),
) -> list[TuneJobPublic]:
    """The server's kept tuning jobs (the last 50 since it started), newest first: a reloaded
    panel shows the latest one's progress or result."""
    return [TuneJobPublic(**j.public()) for j in jobs_for(inst).latest(limit)]


@router.get("/api/tune/jobs/{jid}", response_model=TuneJobPublic)
def get_tune_job(inst: InstrumentDep, jid: int = JobId) -> TuneJobPublic:
    return TuneJobPublic(**jobs_for(inst).get(jid).public())


@router.post("/api/tune/jobs/{jid}/stop", response_model=TuneJobPublic, dependencies=[Depends(may_change)])
def stop_tune_job(inst: InstrumentDep, jid: int = JobId) -> TuneJobPublic:
    """End the search early; the job finishes with the best gains so far."""
    return TuneJobPublic(**jobs_for(inst).stop(jid).public())


class PresetCreate(BaseModel):
    """A name for a finished job's gains preset."""

    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [{"name": "poly7-robust"}]})
    name: str = Field(
        pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$",
        description="1-64 letters, digits, '_', '.', '-', starting with a letter or digit",
    )


@router.post(
    "/api/tune/jobs/{jid}/preset",
    response_model=dict[str, Any],
    status_code=201,
    dependencies=[Depends(may_change)],
)
def save_preset(body: PresetCreate, inst: InstrumentDep, jid: int = JobId) -> dict[str, Any]:
    """Save the job's result again as a preset with this name (409 if taken or the job has
    no result yet); the job's own preset stays."""
    return jobs_for(inst).save_preset(jid, body.name)


@router.get("/api/tune/presets", response_model=list[dict[str, Any]])
def list_presets(inst: InstrumentDep) -> list[dict[str, Any]]:
    """The saved gains presets, each with its gains, predicted figures and provenance."""
    return jobs_for(inst).list_presets()


@router.get("/api/tune/presets/{name}", response_model=dict[str, Any])
def get_preset(inst: InstrumentDep, name: str = PathParam(min_length=1, max_length=200)) -> dict[str, Any]:
    return jobs_for(inst).preset(name)
