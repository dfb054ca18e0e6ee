"""Who may change things: a bearer token when the server has one (always when bound
beyond loopback), and an operator lease so that one client at a time holds control.

Who may see the 3D view (`/view/`, proxied viser): on a server with a token, a client that
shows it: the `Authorization` header, a `bearer.<token>` WebSocket subprotocol, or the view
cookie the panel's sign-in gets (`POST /api/session`). viser's own client can carry only the
cookie (it opens its socket itself, with its own subprotocol). The cookie holds an HMAC of the
token, not the token: it grants the view only (it is sent to /view/ alone, and changes never
accept it), HttpOnly and SameSite=Strict.

While nobody holds the lease, any client may change things; once a client
takes it, only the holder may, until it lapses (lease_s without renewal)
or is released. The emergency stop is never gated by the lease.
"""

from __future__ import annotations

import hashlib
import hmac
import secrets
import threading
import time
from dataclasses import dataclass

from starlette.requests import HTTPConnection

from smalab.backend.api.errors import ApiError
from smalab.backend.api.guard import split_host
from smalab.backend.settings import Settings

LEASE_HEADER = "X-Lease"
BEARER_PROTOCOL = "bearer."  # a token offered as a WebSocket subprotocol, never in a URL
VIEW_COOKIE = "smalab_view"
VIEW_COOKIE_PATH = "/view"


@dataclass
class Lease:
    holder: str
    token: str
    expires: float  # time.monotonic()


class Access:
    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self._lease: Lease | None = None
        self._lock = threading.Lock()

    def check_token(self, request: HTTPConnection) -> None:
        """Refuse a change without the bearer token on a server that has one (one bound
        beyond loopback always has; a loopback server may). The scheme is case-insensitive."""
        if self.settings.auth_token is None:
            return
        if not self.token_ok(request.headers.get("authorization", "")):
            raise ApiError(401, "this server needs 'Authorization: Bearer <token>' for changes")

    def token_ok(self, authorization: str) -> bool:
        """`authorization` is `Bearer <the token>` (any case of `Bearer`)."""
        expected = self.settings.auth_token
        if expected is None:
            return True
        scheme, _, got = authorization.strip().partition(" ")
        return scheme.lower() == "bearer" and hmac.compare_digest(got.strip().encode(), expected.encode())

    # -- the 3D view ------------------------------------------------------------------
    def view_key(self) -> str | None:
        """The view cookie's value: an HMAC of the token (None on a server without one)."""
        if self.settings.auth_token is None:
            return None
        return hmac.new(self.settings.auth_token.encode(), b"smalab 3D view", hashlib.sha256).hexdigest()

    @staticmethod
    def view_cookie_name(conn: HTTPConnection) -> str:
        """One cookie per served port: cookies ignore ports, and two servers on one host
        (with two tokens) must not overwrite each other's."""
        _, port = split_host(conn.headers.get("host", ""))
        return f"{VIEW_COOKIE}_{port}" if port and port.isdigit() else VIEW_COOKIE

    def may_view(self, conn: HTTPConnection) -> bool:
        """The token shown in any of the three ways above, or a server without one."""
        key = self.view_key()
        if key is None or self.token_ok(conn.headers.get("authorization", "")):
            return True
        for proto in conn.scope.get("subprotocols", []) if conn.scope["type"] == "websocket" else []:
            if proto.startswith(BEARER_PROTOCOL) and self.token_ok(f"Bearer {proto[len(BEARER_PROTOCOL) :]}"):
                return True
        cookie = conn.cookies.get(self.view_cookie_name(conn), "")
        return bool(cookie) and hmac.compare_digest(cookie.encode(), key.encode())

    # -- the operator lease ------------------------------------------------------------
    def lease(self) -> Lease | None:
        with self._lock:
            if self._lease is not None and self._lease.expires < time.monotonic():
                self._lease = None
            return self._lease

    def holds(self, token: str | None) -> bool:
        """`token` is the current lease's (a reading: it does not renew it)."""
        lease = self.lease()
        return lease is not None and bool(token) and _same(token or "", lease.token)

    def check_lease(self, request: HTTPConnection) -> None:
        lease = self.lease()
        if lease is None:
            return
        if not _same(request.headers.get(LEASE_HEADER, ""), lease.token):
            left = lease.expires - time.monotonic()
            raise ApiError(423, f"control is held by {lease.holder!r} for {left:.0f} s more; you can watch")
        with self._lock:
            lease.expires = time.monotonic() + self.settings.lease_s

    def acquire(self, holder: str, token: str | None) -> Lease:
        current = self.lease()
        with self._lock:
            if current is not None and not (token and _same(token, current.token)):
                left = current.expires - time.monotonic()
                raise ApiError(409, f"control is held by {current.holder!r} for {left:.0f} s more")
            tok = current.token if current is not None else secrets.token_urlsafe(24)
            self._lease = Lease(holder, tok, time.monotonic() + self.settings.lease_s)
            return self._lease

    def release(self, token: str | None) -> None:
        current = self.lease()
        if current is None:
            return
        if not (token and _same(token, current.token)):
            raise ApiError(423, f"control is held by {current.holder!r}; only they can release it")
        with self._lock:
            self._lease = None


def _same(given: str, secret: str) -> bool:
    """A constant-time comparison of a secret with what a client sent, as bytes: compare_digest
    refuses str with non-ASCII characters (a TypeError, a 500), and a header may carry any."""
    return hmac.compare_digest(given.encode("utf-8", "surrogateescape"), secret.encode())
