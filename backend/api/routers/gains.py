"""The gains requested and applied, and changing them live (merged by the instrument)."""

from __future__ import annotations

from fastapi import APIRouter, Depends

from smalab.backend.api import schemas as s
from smalab.backend.api.deps import InstrumentDep, may_change
from smalab.backend.api.presenters import gains_public

router = APIRouter(tags=["gains"])


@router.get("/api/gains", response_model=s.GainsPublic)
def get_gains(inst: InstrumentDep) -> s.GainsPublic:
    """The gains in force (the paper's preset by default)."""
    return gains_public(inst)


@router.patch("/api/gains", response_model=s.GainsPublic, dependencies=[Depends(may_change)])
def patch_gains(body: s.GainsPatch, inst: InstrumentDep) -> s.GainsPublic:
    """Change gains live; they apply at the next PWM period and go in the run's file.
    With `wire`: only that wire's program in the running run (the gains shown stay those
    asked for every wire; the change is in the run's file and the gains_applied event)."""
    # The partial update goes to the instrument, which merges it under its lock.
    paper = body.paper.model_dump(exclude_none=True) if body.paper is not None else None
    model = body.model.model_dump(exclude_none=True) if body.model is not None else None
    inst.update_gains(paper, model, wire=body.wire)
    return gains_public(inst)
