"""GET /api/health (status, safety, loop timing) and GET /api/rig (what the rig is and takes)."""

from __future__ import annotations

from fastapi import APIRouter

from smalab.backend.api import schemas as s
from smalab.backend.api.deps import LabDep
from smalab.backend.api.presenters import health_public, rig_public

router = APIRouter(tags=["status"])


@router.get("/api/health", response_model=s.HealthPublic)
def get_health(lab: LabDep) -> s.HealthPublic:
    """Status, driver, safety state and the loop's timing."""
    return health_public(lab)


@router.get("/api/rig", response_model=s.RigPublic)
def get_rig(lab: LabDep) -> s.RigPublic:
    """What the rig is and what trajectories it takes: the limits the panel draws."""
    return rig_public(lab.instrument, lab.settings.period_ms)
