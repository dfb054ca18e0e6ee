"""The 3D view's guard: viser's own port, on loopback only, answers only the API's proxy
(`proxy_only`: a request without the proxy's secret header is a 403), and gives no share URL.
"""

from __future__ import annotations

import contextlib
import hmac
import threading
from collections.abc import Iterator
from typing import Any

LOOPBACK = "127.0.0.1"  # viser's own address, always: the API's port proxies it (/view/)
PROXY_PATH = "/view/"  # where the API serves it
PROXY_HEADER = "X-SMA-Lab-View"  # the proxy's proof: without it viser's own port answers 403
_SERVE_PATCH = threading.Lock()


def _no_share_url(*_: object, **__: object) -> None:
    """Refuses viser's share-URL request (a client message) by doing nothing."""
    return None


def drop_share_url(server: Any) -> None:
    """No share URL: on any client's request viser would tunnel the live scene through an
    outside host (share.viser.studio). Its two handlers are taken off viser's message
    dispatch (a message without a handler is ignored), and the method itself is replaced
    in case anything else calls it."""
    from viser import _messages

    infra = server._websock_server  # viser's own message server: no public handle to it
    for kind in (_messages.ShareUrlRequest, _messages.ShareUrlDisconnect):
        if kind in infra._incoming_handlers:
            infra.unregister_handler(kind)
    server.request_share_url = _no_share_url


def proxy_only(inner: Any, secret: str) -> Any:
    """viser's `process_request`, wrapped: a request without the proxy's secret header is
    refused (403) before viser sees it. Loopback is reachable by every local program and by
    every browser tab on this machine (a WebSocket needs no CORS; a rebinding name reaches
    HTTP): only the API's proxy, behind its Host/Origin guard and token, may use viser."""
    from http import HTTPStatus

    def process_request(connection: Any, request: Any) -> Any:
        if not hmac.compare_digest(request.headers.get(PROXY_HEADER, "").encode(), secret.encode()):
            return connection.respond(
                HTTPStatus.FORBIDDEN, "the 3D view is served at /view/ on SMA Lab's API port\n"
            )
        return inner(connection, request) if inner is not None else None

    return process_request


@contextlib.contextmanager
def guarded_viser_serve(secret: str) -> Iterator[list[bool]]:
    """While viser starts its server (in its constructor), its `websockets.asyncio.server.serve`
    passes every handshake through `proxy_only` first. viser gives no hook of its own for this;
    the yielded list says whether the guard was installed (a later viser may start differently)."""
    import websockets.asyncio.server as ws_server

    original = ws_server.serve
    installed: list[bool] = []

    class serve(original):  # type: ignore[misc, valid-type]
        def __init__(self, *args: Any, process_request: Any = None, **kwargs: Any) -> None:
            installed.append(True)
            super().__init__(*args, process_request=proxy_only(process_request, secret), **kwargs)

    with _SERVE_PATCH:
        ws_server.serve = serve  # type: ignore[misc]
        try:
            yield installed
        finally:
            ws_server.serve = original  # type: ignore[misc]
