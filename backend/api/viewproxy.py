"""The 3D view through the API's own port: viser listens on 127.0.0.1 only, and this relays it.

- `GET /view/<path>` fetches viser's client files (one self-contained index.html in viser 1.x)
  from its loopback port with httpx, once, and answers them from memory (gzipped for clients
  that take it); the page gets one small script (`QUIET_URL`, below).
- The WebSocket at `/view` (viser's client connects to its page's URL without the trailing
  slash) is relayed frame by frame to viser's socket with `websockets`, both ways.

Both sit behind the API's Host/Origin guard (`guard.py`, middleware), and on a server with a
token behind `Access.may_view` (the bearer token, `bearer.<token>` subprotocol, or the view
cookie the sign-in sets). Only viser's own subprotocol (`viser-v<version>`) is passed on.
"""

from __future__ import annotations

import asyncio
import contextlib
import gzip
import logging

import httpx
from starlette.requests import Request
from starlette.responses import JSONResponse, Response
from starlette.websockets import WebSocket, WebSocketDisconnect
from websockets.asyncio.client import ClientConnection, connect
from websockets.exceptions import ConnectionClosed, InvalidHandshake
from websockets.typing import Subprotocol

from smalab.backend.view3d_guard import PROXY_HEADER

log = logging.getLogger("smalab.viewproxy")

VISER_PROTOCOL = "viser-v"
MAX_MESSAGE_BYTES = 50 * 1024 * 1024  # viser's own limit for one message
# viser's client, served under a path (/view/), is not at its "default server" and calls
# history.replaceState with the same URL on every render of its socket component: a
# same-document navigation each time (Playwright's clicks wait on them; a busy frame holds
# them). This script, first in the page's head, lets through only a call that changes the URL.
QUIET_URL = (
    b"<script>(()=>{const r=history.replaceState.bind(history);"
    b"history.replaceState=(s,t,u)=>{if(u!=null&&new URL(String(u),location.href).href===location.href)"
    b"return;r(s,t,u);};})();</script>"
)
# Never framed by another site (the panel frames it from its own origin).
FRAMING = {"x-frame-options": "SAMEORIGIN", "content-security-policy": "frame-ancestors 'self'"}
UNSENDABLE = frozenset({1005, 1006, 1015})  # close codes a peer reports but may not send


class ViewProxy:
    """Relays HTTP and WebSocket traffic to viser on 127.0.0.1:`port`."""

    def __init__(self, port: int, secret: str, host: str = "127.0.0.1") -> None:
        self.http_base = f"http://{host}:{port}"
        self.ws_url = f"ws://{host}:{port}/"
        self.proof = {PROXY_HEADER: secret}  # viser's port answers nothing else (view3d_guard.proxy_only)
        self._files: dict[str, tuple[int, str, bytes, bytes]] = {}
        self.client = httpx.AsyncClient(
            base_url=self.http_base, timeout=httpx.Timeout(30.0), headers=self.proof
        )

    async def aclose(self) -> None:
        await self.client.aclose()

    async def page(self, path: str, request: Request) -> Response:
        """One of viser's client files (the query is not passed on: viser's server ignores it,
        and its client reads its own page URL). viser's files are fixed for its version, so each
        is fetched once and kept in memory, gzipped for the clients that take it."""
        cached = self._files.get(path)
        if cached is None:
            try:
                upstream = await self.client.get("/" + path, headers={"accept-encoding": "identity"})
            except httpx.HTTPError as exc:
                log.warning("3D view page %r: %s", path, exc)
                return JSONResponse({"detail": "the 3D view is not running"}, status_code=503)
            body = upstream.content
            ctype = upstream.headers.get("content-type", "application/octet-stream")
            if upstream.status_code == 200 and ctype.startswith("text/html"):
                body = body.replace(b"<head>", b"<head>" + QUIET_URL, 1)
            cached = (upstream.status_code, ctype, body, gzip.compress(body, 6))
            if upstream.status_code == 200:
                self._files[path] = cached
        status, ctype, plain, packed = cached
        headers = {"content-type": ctype, **FRAMING, "cache-control": "private", "vary": "accept-encoding"}
        if "gzip" in request.headers.get("accept-encoding", ""):
            return Response(packed, status_code=status, headers={**headers, "content-encoding": "gzip"})
        return Response(plain, status_code=status, headers=headers)

    async def relay(self, ws: WebSocket) -> None:
        """Open viser's socket with the client's viser subprotocol, accept the client's with
        the one viser chose, then pass every frame on until either side closes."""
        offered = [Subprotocol(p) for p in ws.scope.get("subprotocols", []) if p.startswith(VISER_PROTOCOL)]
        try:
            upstream = await connect(
                self.ws_url,
                subprotocols=offered or None,
                additional_headers=self.proof,
                max_size=MAX_MESSAGE_BYTES,
                compression=None,
                open_timeout=10,
            )
        except (OSError, InvalidHandshake, TimeoutError) as exc:
            log.warning("3D view socket: viser refused or is not running: %s", exc)
            await ws.close(code=1011, reason="the 3D view is not running")
            return
        await ws.accept(subprotocol=upstream.subprotocol)
        async with upstream:
            to_client = asyncio.create_task(_viser_to_client(upstream, ws))
            to_viser = asyncio.create_task(_client_to_viser(ws, upstream))
            done, pending = await asyncio.wait({to_client, to_viser}, return_when=asyncio.FIRST_COMPLETED)
            for task in pending:
                task.cancel()
            for task in pending:
                with contextlib.suppress(asyncio.CancelledError, Exception):
                    await task
            for task in done:
                if not task.cancelled() and task.exception() is not None:
                    log.warning("3D view socket relay ended: %r", task.exception())
        code = upstream.close_code
        if code is None or code in UNSENDABLE:
            code = 1000
        with contextlib.suppress(Exception):  # the client may be gone already
            await ws.close(code=code, reason=(upstream.close_reason or "")[:120])


async def _viser_to_client(upstream: ClientConnection, ws: WebSocket) -> None:
    with contextlib.suppress(ConnectionClosed):
        async for message in upstream:
            if isinstance(message, bytes):
                await ws.send_bytes(message)
            else:
                await ws.send_text(message)


async def _client_to_viser(ws: WebSocket, upstream: ClientConnection) -> None:
    with contextlib.suppress(WebSocketDisconnect, ConnectionClosed):
        while True:
            message = await ws.receive()
            if message["type"] == "websocket.disconnect":
                return
            if message.get("bytes") is not None:
                await upstream.send(message["bytes"])
            elif message.get("text") is not None:
                await upstream.send(message["text"])
