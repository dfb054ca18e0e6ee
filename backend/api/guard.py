"""Same-origin guard: no control of the rig from another web page (DNS rebinding, cross-site forms).

A browser tab on any site can send requests to a server on this machine's
loopback. Like Jupyter's server, this one does not trust the browser:

- **Host**: every HTTP request and WebSocket must name a host the server is
  served as: an IP literal that is loopback, the bound address (any address
  when bound to all interfaces), `localhost`, or a name in
  `settings.allowed_hosts` ("*" allows any). DNS rebinding always shows the
  attacker's own name here, so it is refused.
- **Origin**: a state-changing request (POST, PUT, PATCH, DELETE) or a
  WebSocket that carries an Origin must come from the panel's own origin
  (the Origin's host:port equal to the Host, and an allowed host).
- **Proof**: a state-changing request must also carry something a cross-site
  page cannot send without a CORS preflight (which this server never
  grants): `Content-Type: application/json`, an `Authorization` header, or
  the `X-SMA-Lab` header (any value; the panel sends it). A text/plain or
  multipart form from another site fails this even where a browser omits Origin.

`POST /api/estop` is exempt from all three: turning every output off must
work for anyone, from anywhere, always (a fail-safe: the worst a stranger can
do with it is stop the rig).
"""

from __future__ import annotations

import ipaddress
import json
from collections.abc import Iterable
from urllib.parse import urlsplit

from starlette.types import ASGIApp, Receive, Scope, Send

PROOF_HEADER = "x-sma-lab"
CHANGES = frozenset({"POST", "PUT", "PATCH", "DELETE"})
OPEN_TO_ALL = frozenset({"/api/estop"})
WILDCARD_BINDS = frozenset({"0.0.0.0", "::", ""})


def split_host(host: str) -> tuple[str, str | None]:
    """`name:port` or `[v6]:port` -> (name, port); the name lower case, without brackets."""
    host = host.strip().lower()
    if host.startswith("["):
        end = host.find("]")
        if end < 0:
            return host, None
        name, rest = host[1:end], host[end + 1 :]
        return name, rest[1:] if rest.startswith(":") else None
    if host.count(":") == 1:
        name, port = host.split(":")
        return name, port
    return host, None


class HostPolicy:
    """Which Host names this server answers to."""

    def __init__(self, bound_host: str, allowed: Iterable[str] = ()) -> None:
        bound = bound_host.strip("[]").lower()
        self.any_ip = bound in WILDCARD_BINDS
        self.names = {"localhost", bound, *(a.strip().lower() for a in allowed)}
        self.any_name = "*" in self.names

    def allows(self, name: str) -> bool:
        if self.any_name or name in self.names:
            return True
        try:
            ip = ipaddress.ip_address(name)
        except ValueError:
            return False  # a name not configured: what DNS rebinding looks like
        return ip.is_loopback or self.any_ip


class SameOriginGuard:
    """ASGI middleware applying the checks above; refusals are 403 {"detail": ...} or a
    WebSocket closed with code 1008 before it is accepted."""

    def __init__(self, app: ASGIApp, policy: HostPolicy) -> None:
        self.app = app
        self.policy = policy

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        problem = self.problem(scope)
        if problem is None:
            await self.app(scope, receive, send)
        elif scope["type"] == "websocket":
            await send({"type": "websocket.close", "code": 1008, "reason": problem[:120]})
        else:
            body = json.dumps({"detail": problem}).encode()
            await send(
                {
                    "type": "http.response.start",
                    "status": 403,
                    "headers": [
                        (b"content-type", b"application/json"),
                        (b"content-length", str(len(body)).encode()),
                    ],
                }
            )
            await send({"type": "http.response.body", "body": body})

    def problem(self, scope: Scope) -> str | None:
        """Why this request is refused, or None."""
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope["headers"]}
        is_ws = scope["type"] == "websocket"
        method = "GET" if is_ws else scope["method"]
        if method == "POST" and scope["path"] in OPEN_TO_ALL:
            return None
        host = headers.get("host", "")
        name, _ = split_host(host)
        if not self.policy.allows(name):
            return (
                f"host {host!r} is not one this server is served as "
                "(add it to SMALAB_ALLOWED_HOSTS if it should be)"
            )
        if not (is_ws or method in CHANGES):
            return None
        origin = headers.get("origin")
        if origin is not None:
            parts = urlsplit(origin)
            if origin == "null" or not parts.netloc or parts.netloc.lower() != host.strip().lower():
                return f"origin {origin!r} is not this panel's own (http://{host}): refused"
        if is_ws:
            return None
        ctype = headers.get("content-type", "").split(";")[0].strip().lower()
        if ctype == "application/json" or "authorization" in headers or PROOF_HEADER in headers:
            return None
        return (
            "a change needs a same-origin proof: send JSON (Content-Type: application/json), "
            "an Authorization header, or the X-SMA-Lab header"
        )
