"""Safety and control: the emergency stop (open to every client), reset, and the operator lease."""

from __future__ import annotations

import time

from fastapi import APIRouter, Depends, Request, Response

from smalab.backend.api import schemas as s
from smalab.backend.api.access import LEASE_HEADER
from smalab.backend.api.deps import LabDep, may_change
from smalab.backend.api.presenters import health_public

router = APIRouter()


@router.post("/api/estop", response_model=s.SafetyAction, tags=["safety"])
def estop(lab: LabDep) -> s.SafetyAction:
    """Every output off now, latched until reset. Open to every client, always."""
    lab.instrument.estop("api")
    return s.SafetyAction(
        detail="emergency stop sent: outputs off within one tick", safety=health_public(lab).safety
    )


@router.post("/api/reset", response_model=s.SafetyAction, tags=["safety"], dependencies=[Depends(may_change)])
def reset(lab: LabDep) -> s.SafetyAction:
    """Clear a latched trip (refused while the cause remains)."""
    lab.instrument.reset()
    return s.SafetyAction(detail="reset sent", safety=health_public(lab).safety)


@router.get("/api/session", response_model=s.SessionPublic, tags=["control"])
def get_session(request: Request, lab: LabDep) -> s.SessionPublic:
    """Whether this server needs the token for changes, and whether this request carried it
    (the panel's sign-in checks a token here before keeping it)."""
    required = lab.settings.auth_token is not None
    return s.SessionPublic(
        token_required=required, signed_in=lab.access.token_ok(request.headers.get("authorization", ""))
    )


@router.post("/api/lease", response_model=s.LeaseGranted, tags=["control"])
def take_lease(body: s.LeaseCreate, request: Request, lab: LabDep) -> s.LeaseGranted:
    """Take (or renew, with your X-Lease header) the operator lease."""
    lab.access.check_token(request)
    lease = lab.access.acquire(body.holder, request.headers.get(LEASE_HEADER))
    left_s = lease.expires - time.monotonic()
    return s.LeaseGranted(holder=lease.holder, token=lease.token, expires_in_s=left_s)


@router.delete("/api/lease", status_code=204, tags=["control"])
def release_lease(request: Request, lab: LabDep) -> Response:
    lab.access.check_token(request)
    lab.access.release(request.headers.get(LEASE_HEADER))
    return Response(status_code=204)
