"""The telemetry WebSocket, /ws/telemetry (the messages: `smalab.backend.api.telemetry`)."""

from __future__ import annotations

from fastapi import APIRouter, WebSocket

from smalab.backend.api.deps import lab
from smalab.backend.api.presenters import health_public
from smalab.backend.api.telemetry import StatusMessage

router = APIRouter()


@router.websocket("/ws/telemetry")
async def ws_telemetry(ws: WebSocket) -> None:
    """Typed messages (docs/api.md): status on connect, then telemetry batches
    about 50 times a second carrying every tick, run events, safety events."""
    state = lab(ws)
    await ws.accept()
    hello = StatusMessage(health=health_public(state).model_dump(mode="json"))
    await state.hub.serve(ws, hello)
