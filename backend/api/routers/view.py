"""The 3D view: its page and socket through the API's port (/view/, proxied to viser on
loopback), what it last drew, and replaying a stored run into it (watching only)."""

from __future__ import annotations

from fastapi import APIRouter, Request, Response, WebSocket
from fastapi.responses import JSONResponse, RedirectResponse

from smalab.backend.api import schemas as s
from smalab.backend.api.deps import LabDep, lab, run_row
from smalab.backend.api.routers.params import RunId
from smalab.backend.view3d_guard import PROXY_PATH

router = APIRouter()
SIGN_IN = (
    "the 3D view needs the token on this server: sign in (the panel), or send 'Authorization: Bearer <token>'"
)


@router.post("/api/runs/{rid}/replay", response_model=s.ViewPublic, status_code=202, tags=["runs", "view"])
def replay_run(body: s.ReplayRequest, request: Request, lab: LabDep, rid: int = RunId) -> s.ViewPublic:
    """Play a stored run into the 3D view, or move / pause / speed up its replay (the panel's
    timeline): changes nothing on the rig, but what every watcher sees, so it needs the token
    on a server with one. A time outside the run is a 422."""
    lab.access.check_token(request)
    row = run_row(lab.instrument, rid)
    lab.view.replay(
        rid,
        lambda: lab.instrument.run_table(row),
        speed=body.speed,
        t_s=body.t_s,
        paused=body.paused,
        hold=body.hold,
    )
    return s.ViewPublic(**lab.view.snapshot())


@router.delete("/api/view/replay", response_model=s.ViewPublic, tags=["view"])
def stop_replay(request: Request, lab: LabDep) -> s.ViewPublic:
    """End the replay going (if any): the view shows live telemetry again."""
    lab.access.check_token(request)
    lab.view.stop_replay()
    return s.ViewPublic(**lab.view.snapshot())


@router.get("/api/view", response_model=s.ViewPublic, tags=["view"])
def get_view(lab: LabDep) -> s.ViewPublic:
    """What the 3D view last drew, read from its scene handles."""
    return s.ViewPublic(**lab.view.snapshot())


@router.get(PROXY_PATH.rstrip("/"), include_in_schema=False)
def view_root() -> RedirectResponse:
    return RedirectResponse(PROXY_PATH, status_code=307)


@router.get(PROXY_PATH + "{path:path}", include_in_schema=False)
async def view_page(path: str, request: Request, lab: LabDep) -> Response:
    """viser's client files (its page), for a client that may see the view."""
    if not lab.access.may_view(request):
        return JSONResponse({"detail": SIGN_IN}, status_code=401)
    return await lab.view_proxy.page(path, request)


@router.websocket(PROXY_PATH.rstrip("/"))
@router.websocket(PROXY_PATH + "{path:path}")
async def view_socket(ws: WebSocket) -> None:
    """viser's socket, relayed; refused (1008) before it opens without the token on a server
    that has one (Host and Origin are the guard's)."""
    state = lab(ws)
    if not state.access.may_view(ws):
        await ws.close(code=1008, reason="the 3D view needs the token: sign in")
        return
    await state.view_proxy.relay(ws)
