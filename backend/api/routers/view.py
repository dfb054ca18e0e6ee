"""The 3D view: what it last drew, and replaying a stored run into it (watching only)."""

from __future__ import annotations

from fastapi import APIRouter, Request

from smalab.backend.api import schemas as s
from smalab.backend.api.deps import LabDep, run_row
from smalab.backend.api.routers.params import RunId

router = APIRouter()


@router.post("/api/runs/{rid}/replay", response_model=s.ViewPublic, status_code=202, tags=["runs", "view"])
def replay_run(body: s.ReplayRequest, request: Request, lab: LabDep, rid: int = RunId) -> s.ViewPublic:
    """Play a stored run into the 3D view (changes nothing on the rig, but what every watcher
    sees: needs the token on a server with one)."""
    lab.access.check_token(request)
    table = lab.instrument.run_table(run_row(lab.instrument, rid))
    lab.view.replay(rid, table, body.speed)
    return s.ViewPublic(**lab.view.snapshot())


@router.get("/api/view", response_model=s.ViewPublic, tags=["view"])
def get_view(lab: LabDep) -> s.ViewPublic:
    """What the 3D view last drew, read from its scene handles."""
    return s.ViewPublic(**lab.view.snapshot())
