"""Runs: start (or queue), list, read, stop, and their data as CSV and HDF5."""

from __future__ import annotations

import io
from pathlib import Path

from fastapi import APIRouter, Depends, Response
from fastapi.responses import FileResponse

from smalab.backend.api import schemas as s
from smalab.backend.api.deps import InstrumentDep, may_change, run_row
from smalab.backend.api.presenters import merged_gains, run_public
from smalab.backend.api.routers.params import RunId
from smalab.backend.control.program import WireGains
from smalab.backend.errors import NotFound
from smalab.backend.instrument import WireProgram
from smalab.backend.storage import runfile

router = APIRouter(tags=["runs"])


@router.post("/api/runs", response_model=s.RunPublic, status_code=201, dependencies=[Depends(may_change)])
def post_run(body: s.RunCreate, inst: InstrumentDep) -> s.RunPublic:
    """Start a run (or queue it behind the one running)."""
    paper, model = merged_gains(inst, body.gains)
    wires = None
    if body.wires is not None:  # one program per wire; a wire's own gains over the run's
        wires = [
            WireProgram(w.wire, w.trajectory_id, w.controller,
                        WireGains(*merged_gains(inst, w.gains, (paper, model))) if w.gains else None)
            for w in body.wires
        ]  # fmt: skip
    run = inst.create_run(
        body.trajectory_id, body.controller, paper, model, body.seed, body.preheat, wires=wires
    )
    return run_public(run, inst.rig.n_wires)


@router.get("/api/runs", response_model=s.RunsPublic)
def list_runs(inst: InstrumentDep) -> s.RunsPublic:
    data = [run_public(r, inst.rig.n_wires) for r in inst.index.runs()]
    return s.RunsPublic(data=data, count=len(data))


@router.get("/api/runs/{rid}", response_model=s.RunPublic)
def get_run(inst: InstrumentDep, rid: int = RunId) -> s.RunPublic:
    return run_public(run_row(inst, rid), inst.rig.n_wires)


@router.post("/api/runs/{rid}/stop", response_model=s.RunPublic, dependencies=[Depends(may_change)])
def stop_run(inst: InstrumentDep, rid: int = RunId) -> s.RunPublic:
    return run_public(inst.stop_run(rid), inst.rig.n_wires)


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
