"""A run's notes: the operator's text at a run time, stored with the run's events and in its
file (GET /api/runs/{id}/events lists them with the loop's, kind "note")."""

from __future__ import annotations

from fastapi import APIRouter, Depends

from smalab.backend.api import schemas as s
from smalab.backend.api.deps import InstrumentDep, may_change
from smalab.backend.api.routers.params import RunId

router = APIRouter(tags=["runs"])


@router.post(
    "/api/runs/{rid}/notes", response_model=s.NotePublic, status_code=201, dependencies=[Depends(may_change)]
)
def post_note(body: s.NoteCreate, inst: InstrumentDep, rid: int = RunId) -> s.NotePublic:
    """Note `text` at run time `t_s` (s from the run's start) of a running or finished run.
    404: no such run; 409: it has not started; 422: no text, over 2000 characters, or a time
    outside the run (nothing stored then)."""
    record = inst.notes.add(rid, body.t_s, body.text)
    return s.NotePublic(**record)
