"""GET /api/health (status, safety, loop timing) and GET /api/rig (what the rig is and takes)."""

from __future__ import annotations

from fastapi import APIRouter, Request

from smalab.backend.api import schemas as s
from smalab.backend.api.access import LEASE_HEADER
from smalab.backend.api.deps import LabDep
from smalab.backend.api.presenters import health_public, rig_public

router = APIRouter(tags=["status"])


@router.get("/api/health", response_model=s.HealthPublic)
def get_health(request: Request, lab: LabDep) -> s.HealthPublic:
    """Status, driver, safety state and the loop's timing; with an X-Lease header, whether
    the lease is the asker's (a reading, not a use: it does not renew the lease)."""
    return health_public(lab, request.headers.get(LEASE_HEADER))


@router.get("/api/rig", response_model=s.RigPublic)
def get_rig(lab: LabDep) -> s.RigPublic:
    """What the rig is and what trajectories it takes: the limits the panel draws."""
    return rig_public(lab.instrument, lab.settings.period_ms)
