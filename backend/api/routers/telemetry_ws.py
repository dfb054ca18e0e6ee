"""The telemetry WebSocket, /ws/telemetry (the hub: `api.telemetry`; the messages: `api.ws_messages`)."""

from __future__ import annotations

from fastapi import APIRouter, WebSocket

from smalab.backend.api.deps import lab
from smalab.backend.api.presenters import health_public
from smalab.backend.api.ws_messages import StatusMessage

router = APIRouter()
PROTOCOL = "smalab"
BEARER = "bearer."  # the panel's token rides as a subprotocol `bearer.<token>`, never in the URL


@router.websocket("/ws/telemetry")
async def ws_telemetry(ws: WebSocket) -> None:
    """Typed messages (docs/api.md): status on connect, then telemetry batches
    about 50 times a second carrying every tick, run events, safety events.

    Watching needs no token (as every GET); a client that offers one (subprotocols
    `smalab`, `bearer.<token>`) is refused when it is wrong, so a sign-in shows at once."""
    state = lab(ws)
    offered = ws.scope.get("subprotocols", [])
    token = next((p[len(BEARER) :] for p in offered if p.startswith(BEARER)), None)
    if token is not None and not state.access.token_ok(f"Bearer {token}"):
        await ws.close(code=1008, reason="wrong token")
        return
    await ws.accept(subprotocol=PROTOCOL if PROTOCOL in offered else None)
    hello = StatusMessage(health=health_public(state).model_dump(mode="json"))
    await state.hub.serve(ws, hello)
