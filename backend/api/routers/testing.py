"""Test-only commands, included when `settings.allow_test_commands` (never in the schema)."""

from __future__ import annotations

from fastapi import APIRouter

from smalab.backend.api import schemas as s
from smalab.backend.api.deps import InstrumentDep
from smalab.backend.loop.messages import Stall

router = APIRouter(include_in_schema=False)


@router.post("/api/test/stall")
def stall(body: s.StallRequest, inst: InstrumentDep) -> s.Message:
    """Tests only: block the loop for `ms` (to exercise the watchdog)."""
    inst.send(Stall(body.ms))
    return s.Message(detail=f"loop stalled for {body.ms:g} ms")
