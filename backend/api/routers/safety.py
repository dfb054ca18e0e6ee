"""Safety and control: the emergency stop (open to every client), reset, and the operator lease."""

from __future__ import annotations

import queue
import time
from collections.abc import Callable

from fastapi import APIRouter, Depends, Request, Response

from smalab.backend.api import schemas as s
from smalab.backend.api.access import LEASE_HEADER, VIEW_COOKIE_PATH
from smalab.backend.api.deps import LabDep, may_change
from smalab.backend.api.errors import ApiError
from smalab.backend.api.presenters import health_public
from smalab.backend.errors import Conflict
from smalab.backend.instrument import Instrument
from smalab.backend.instrument.listeners import NoteAdded, Notification, PlanningNote, Telemetry
from smalab.backend.loop import messages as m

router = APIRouter()
CONFIRM_S = 5.0  # how long a safety command waits for the loop's answer (a hang guard: ~1 tick)


def send_and_wait(
    inst: Instrument, send: Callable[[], None], answers: Callable[[m.Event], bool]
) -> m.Event | None:
    """Send a command to the loop and wait for its answering event, so that the reply shows the
    state after the command, not before it (the instrument notifies its listeners only after it
    has applied the event). None if the loop did not answer within CONFIRM_S."""
    got: queue.SimpleQueue[m.Event] = queue.SimpleQueue()

    def listener(note: Notification) -> None:
        if not isinstance(note, Telemetry | NoteAdded | PlanningNote) and answers(note):
            got.put(note)

    unsubscribe = inst.subscribe(listener)
    try:
        send()
        return got.get(timeout=CONFIRM_S)
    except queue.Empty:
        return None
    finally:
        unsubscribe()


@router.post("/api/estop", response_model=s.SafetyAction, tags=["safety"])
def estop(lab: LabDep) -> s.SafetyAction:
    """Every output off now, latched until reset. Open to every client, always. Answers once the
    loop has tripped (its safety state as it is then)."""
    inst = lab.instrument
    if health_public(lab).safety.tripped:  # the loop latches once: no new trip event will come
        inst.estop("api")
        detail = "emergency stop sent: outputs off; the rig was already tripped"
    else:
        answer = send_and_wait(inst, lambda: inst.estop("api"), lambda ev: isinstance(ev, m.Tripped))
        detail = (
            "emergency stop: outputs off" if answer else "emergency stop sent: the loop has not answered yet"
        )
    return s.SafetyAction(detail=detail, safety=health_public(lab).safety)


@router.post("/api/reset", response_model=s.SafetyAction, tags=["safety"], dependencies=[Depends(may_change)])
def reset(lab: LabDep) -> s.SafetyAction:
    """Clear a latched trip; answers with the state after it, or 409 with the reason while the
    cause remains (a wire still above the limit)."""
    inst = lab.instrument
    answer = send_and_wait(
        inst,
        inst.reset,
        lambda ev: isinstance(ev, m.ResetDone) or (isinstance(ev, m.Refused) and ev.run_id is None),
    )
    if isinstance(answer, m.Refused):
        raise Conflict(f"reset refused: {answer.reason}")
    detail = "reset done" if answer else "reset sent: the loop has not answered yet"
    return s.SafetyAction(detail=detail, safety=health_public(lab).safety)


@router.get("/api/session", response_model=s.SessionPublic, tags=["control"])
def get_session(request: Request, lab: LabDep) -> s.SessionPublic:
    """Whether this server needs the token for changes, and whether this request carried it
    (the panel's sign-in checks a token here before keeping it)."""
    required = lab.settings.auth_token is not None
    return s.SessionPublic(
        token_required=required, signed_in=lab.access.token_ok(request.headers.get("authorization", ""))
    )


@router.post("/api/session", response_model=s.SessionPublic, tags=["control"])
def sign_in(request: Request, response: Response, lab: LabDep) -> s.SessionPublic:
    """Sign in with 'Authorization: Bearer <token>': 401 with a message for a wrong or missing
    token; with the right one, the 3D view's cookie (its HMAC, HttpOnly, SameSite=Strict, sent
    to /view/ only: viser's own client cannot send a header). A server without a token: no-op."""
    access = lab.access
    if lab.settings.auth_token is None:
        return s.SessionPublic(token_required=False, signed_in=True)
    if not access.token_ok(request.headers.get("authorization", "")):
        given = "authorization" in request.headers
        raise ApiError(
            401, "wrong token: not signed in" if given else "sign-in needs 'Authorization: Bearer <token>'"
        )
    key = access.view_key()
    assert key is not None
    response.set_cookie(
        access.view_cookie_name(request),
        key,
        path=VIEW_COOKIE_PATH,
        httponly=True,
        samesite="strict",
        secure=request.url.scheme == "https",
    )
    return s.SessionPublic(token_required=True, signed_in=True)


@router.delete("/api/session", response_model=s.SessionPublic, tags=["control"])
def sign_out(request: Request, response: Response, lab: LabDep) -> s.SessionPublic:
    """Forget the 3D view's cookie (the panel forgets its token itself)."""
    response.delete_cookie(
        lab.access.view_cookie_name(request), path=VIEW_COOKIE_PATH, httponly=True, samesite="strict"
    )
    required = lab.settings.auth_token is not None
    return s.SessionPublic(token_required=required, signed_in=not required)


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
