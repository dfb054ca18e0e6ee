"""Runs: start (or queue), list and search, read, edit their metadata, stop, and their data
as CSV, HDF5 and netCDF; the queue: list it, remove a run from it."""

from __future__ import annotations

import io
from dataclasses import replace
from pathlib import Path
from typing import Annotated

import numpy as np
from fastapi import APIRouter, Depends, Query, Response
from fastapi.responses import FileResponse

from smalab.backend import export
from smalab.backend.api import schemas as s
from smalab.backend.api.deps import InstrumentDep, may_change, run_row
from smalab.backend.api.presenters import merged_gains, run_public
from smalab.backend.api.routers.params import RunId
from smalab.backend.control.program import WireGains
from smalab.backend.errors import NotFound
from smalab.backend.instrument import WireProgram
from smalab.backend.storage import metadata, runfile

router = APIRouter(tags=["runs"])


@router.post("/api/runs", response_model=s.RunPublic, status_code=201, dependencies=[Depends(may_change)])
def post_run(body: s.RunCreate, inst: InstrumentDep) -> s.RunPublic:
    """Start a run (or queue it behind the one running): one trajectory on every wire, one
    program per wire, or a joint run (`joints`: a joint-angle trajectory, planned)."""
    paper, model = merged_gains(inst, body.gains)
    wires = None
    if body.wires is not None:  # one program per wire; a wire's own gains over the run's
        wires = [
            WireProgram(w.wire, w.trajectory_id, w.controller,
                        WireGains(*merged_gains(inst, w.gains, (paper, model))) if w.gains else None)
            for w in body.wires
        ]  # fmt: skip
    given = body.metadata.model_dump(exclude_none=True) if body.metadata is not None else {}
    meta = metadata.checked(metadata.over_defaults(inst.settings.run_metadata, given))  # 422 before anything
    if body.joints is not None:  # a joint run: the planner's programs (docs/joints.md)
        j = body.joints
        if body.gains is None or body.gains.model is None or body.gains.model.ki_per_s is None:
            # the model controller's integral off unless the request sets it, as the headless joint
            # runs have it (JointRunOptions): on a ramp it winds up and the wire settles too hot,
            # which a one-way pair cannot undo (docs/joints.md "the model controller without its integral")
            model = replace(model, ki_per_s=0.0)
        req = inst.joints.request(j.trajectory, j.trajectory_id, j.rule, j.early_C, j.stretch, j.tip_path)
        run = inst.joints.create_run(req, body.controller, paper, model, body.seed, metadata=meta)
        return run_public(run, inst.rig.n_wires)
    run = inst.create_run(  # the metadata in the index with the run, and in its file from its start
        body.trajectory_id, body.controller, paper, model, body.seed, body.preheat, wires=wires, metadata=meta
    )
    return run_public(run, inst.rig.n_wires)


@router.get("/api/runs", response_model=s.RunsPublic)
def list_runs(
    inst: InstrumentDep,
    q: Annotated[str | None, Query(max_length=200, description="text in the metadata or the uuid")] = None,
    tag: Annotated[list[str] | None, Query(max_length=32, description="a tag it has (repeat: all)")] = None,
) -> s.RunsPublic:
    """Every run, or those whose metadata matches: `q` anywhere in it (case-insensitive) and every `tag`."""
    rows = inst.index.search(q, tag or []) if q or tag else inst.index.runs()
    data = [run_public(r, inst.rig.n_wires) for r in rows]
    return s.RunsPublic(data=data, count=len(data))


@router.patch("/api/runs/{rid}", response_model=s.RunPublic, dependencies=[Depends(may_change)])
def patch_run(body: s.RunMetadata, inst: InstrumentDep, rid: int = RunId) -> s.RunPublic:
    """Edit a run's metadata, before, during or after it runs (a JSON merge patch, see
    RunMetadata): kept in the index and mirrored into its file's attributes; its data is
    never rewritten."""
    run_row(inst, rid)
    return run_public(inst.recorder.set_metadata(rid, body.model_dump(exclude_unset=True)), inst.rig.n_wires)


@router.get("/api/runs/{rid}", response_model=s.RunPublic)
def get_run(inst: InstrumentDep, rid: int = RunId) -> s.RunPublic:
    return run_public(run_row(inst, rid), inst.rig.n_wires)


@router.post("/api/runs/{rid}/stop", response_model=s.RunPublic, dependencies=[Depends(may_change)])
def stop_run(inst: InstrumentDep, rid: int = RunId) -> s.RunPublic:
    return run_public(inst.stop_run(rid), inst.rig.n_wires)


@router.get("/api/runs/{rid}/events", response_model=s.RunEventsPublic)
def run_events(inst: InstrumentDep, rid: int = RunId) -> s.RunEventsPublic:
    """The run's events (gain changes, preheat done, trips, its end), each with its run time
    `run_t_s` (from the run's start); while it runs, every one so far (its file's and those
    its recorder has not yet flushed)."""
    events = inst.recorder.run_events(run_row(inst, rid))
    t0 = next((e["t_s"] for e in events if e.get("kind") == "run_started" and "t_s" in e), None)
    data = [{**e, "run_t_s": e["t_s"] - t0 if t0 is not None and "t_s" in e else None} for e in events]
    return s.RunEventsPublic(data=data, count=len(data))


@router.get("/api/queue", response_model=s.QueuePublic)
def list_queue(inst: InstrumentDep) -> s.QueuePublic:
    """The queued runs, in the order they will start, and the run they wait behind."""
    queued, running = inst.queued_runs()
    data = [run_public(r, inst.rig.n_wires) for r in queued]
    return s.QueuePublic(data=data, count=len(data), running=running)


@router.delete("/api/queue/{rid}", response_model=s.RunPublic, dependencies=[Depends(may_change)])
def remove_from_queue(inst: InstrumentDep, rid: int = RunId) -> s.RunPublic:
    """Take a queued run off the queue: it ends `stopped` ("removed from the queue") without
    having run. 404: no such run; 409: it is not queued (running or ended: stop it instead)."""
    return run_public(inst.remove_queued(rid), inst.rig.n_wires)


@router.get(
    "/api/runs/{rid}/data.csv",
    response_class=Response,
    responses={200: {"content": {"text/csv": {}}, "description": "one row per tick"}},
)
def run_csv(inst: InstrumentDep, rid: int = RunId) -> Response:
    """One row per tick, the columns of `smalab simulate --csv`."""
    run = run_row(inst, rid)
    text = inst.run_table(run).csv_text()
    return Response(
        text,
        media_type="text/csv",
        headers={"Content-Disposition": f'attachment; filename="run-{rid}.csv"'},
    )


@router.get("/api/runs/{rid}/stress", response_model=s.RunStressPublic)
def run_stress(inst: InstrumentDep, rid: int = RunId) -> s.RunStressPublic:
    """The run's force sensing, one row per PWM period: what its file holds (written at its
    end), else computed now from its temperature and encoder (a run still going). 404: no data."""
    run = run_row(inst, rid)
    path = Path(run.path)
    if not path.exists():
        raise NotFound(f"run {rid} has no data yet")
    _, cols, _ = runfile.read(path)
    if len(cols["t_s"]) == 0:  # a file made a moment ago: no ticks yet
        return s.RunStressPublic(t_s=[], stress_MPa=[], stress_sd_MPa=[])
    if "stress_MPa" not in cols:
        cols = {**cols, **inst.tables.derived_columns(path)}
    n = len(cols["t_s"])
    # Each period's first tick (the stress is held over its ticks) and the run's last, so the
    # plot spans the run's time as the others do.
    rows = np.unique(np.append(np.arange(0, n, max(1, inst.per)), n - 1))

    def per_wire(name: str) -> list[list[float | None]]:
        v = np.asarray(cols[name], dtype=np.float64)[rows]
        return [[float(x) if np.isfinite(x) else None for x in v[:, w]] for w in range(v.shape[1])]

    return s.RunStressPublic(
        t_s=[float(x) for x in np.asarray(cols["t_s"], dtype=np.float64)[rows]],
        stress_MPa=per_wire("stress_MPa"),
        stress_sd_MPa=per_wire("stress_sd_MPa"),
    )


@router.get(
    "/api/runs/{rid}/data.nc",
    response_class=Response,
    responses={
        200: {"content": {"application/x-netcdf": {}}, "description": "netCDF-4, as load_run reads it"}
    },
)
def run_nc(inst: InstrumentDep, rid: int = RunId) -> Response:
    """The run as netCDF-4 (h5netcdf): dimensions time and wire, units in each variable's attrs,
    metadata and attributes global, events as `events` (a snapshot while it runs)."""
    run = run_row(inst, rid)
    path = Path(run.path)
    if not path.exists():
        raise NotFound(f"run {rid} has no data yet")
    data = export.netcdf_bytes(export.dataset(path))
    return Response(
        data,
        media_type="application/x-netcdf",
        headers={"Content-Disposition": f'attachment; filename="run-{rid}.nc"'},
    )


@router.get(
    "/api/runs/{rid}/data.h5",
    response_class=Response,
    responses={200: {"content": {"application/x-hdf5": {}}, "description": "the run's HDF5 file"}},
)
def run_h5(inst: InstrumentDep, rid: int = RunId) -> Response:
    run = run_row(inst, rid)
    path = Path(run.path)
    if not path.exists():
        raise NotFound(f"run {rid} has no data yet")
    name = f"run-{rid}.h5"
    if run.state != "running":
        return FileResponse(path, media_type="application/x-hdf5", filename=name)
    # Still being written: a consistent snapshot of what is there so far.
    attrs, cols, events = runfile.read(path)
    buf = io.BytesIO()
    runfile.write_plain(buf, {**attrs, "state": "running (snapshot)"}, cols, events)
    return Response(
        buf.getvalue(),
        media_type="application/x-hdf5",
        headers={"Content-Disposition": f'attachment; filename="{name}"'},
    )
