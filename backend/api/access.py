"""Who may change things: a bearer token when bound beyond loopback, and
an operator lease so that one client at a time holds control.

While nobody holds the lease, any client may change things; once a client
takes it, only the holder may, until it lapses (lease_s without renewal)
or is released. The emergency stop is never gated by the lease.
"""

from __future__ import annotations

import hmac
import secrets
import threading
import time
from dataclasses import dataclass

from fastapi import Request

from smalab.backend.api.errors import ApiError
from smalab.backend.settings import Settings

LEASE_HEADER = "X-Lease"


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

    def check_token(self, request: Request) -> None:
        """Refuse a change without the bearer token when not on loopback."""
        if self.settings.loopback:
            return
        expected = self.settings.auth_token or ""
        got = request.headers.get("authorization", "")
        if not (got.startswith("Bearer ") and hmac.compare_digest(got[7:], expected)):
            raise ApiError(401, "this server needs 'Authorization: Bearer <token>' for changes")

    def lease(self) -> Lease | None:
        with self._lock:
            if self._lease is not None and self._lease.expires < time.monotonic():
                self._lease = None
            return self._lease

    def check_lease(self, request: Request) -> None:
        lease = self.lease()
        if lease is None:
            return
        if not hmac.compare_digest(request.headers.get(LEASE_HEADER, ""), lease.token):
            left = lease.expires - time.monotonic()
            raise ApiError(423, f"control is held by {lease.holder!r} for {left:.0f} s more; you can watch")
        with self._lock:
            lease.expires = time.monotonic() + self.settings.lease_s

    def acquire(self, holder: str, token: str | None) -> Lease:
        current = self.lease()
        with self._lock:
            if current is not None and not (token and hmac.compare_digest(token, current.token)):
                left = current.expires - time.monotonic()
                raise ApiError(409, f"control is held by {current.holder!r} for {left:.0f} s more")
            tok = current.token if current is not None else secrets.token_urlsafe(24)
            self._lease = Lease(holder, tok, time.monotonic() + self.settings.lease_s)
            return self._lease

    def release(self, token: str | None) -> None:
        current = self.lease()
        if current is None:
            return
        if not (token and hmac.compare_digest(token, current.token)):
            raise ApiError(423, f"control is held by {current.holder!r}; only they can release it")
        with self._lock:
            self._lease = None
