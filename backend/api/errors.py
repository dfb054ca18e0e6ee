"""The API's errors: the domain errors of `smalab.backend.errors` mapped to their HTTP
status in one place, and the refusals that belong to HTTP itself (a missing token, a
body too large, the wrong media type, the operator lease)."""

from __future__ import annotations

from smalab.backend.errors import Conflict, InstrumentError, Invalid, NotFound, Unavailable
from smalab.backend.storage.errors import CorruptRunFile, StorageError, StorageFull

STATUS: dict[type[Exception], int] = {
    NotFound: 404,
    Conflict: 409,
    Invalid: 422,
    Unavailable: 503,
    CorruptRunFile: 422,
    StorageFull: 507,
    StorageError: 409,
}


def status_of(exc: Exception) -> int:
    """The HTTP status of a domain or storage error (the most specific kind wins)."""
    for kind in type(exc).__mro__:
        if kind in STATUS:
            return STATUS[kind]
    return 400 if isinstance(exc, InstrumentError) else 500


class ApiError(Exception):
    """A refusal that is HTTP's own: 401 (token), 409/423 (lease), 413 (size), 415 (media type)."""

    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status
