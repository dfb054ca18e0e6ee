"""The API's errors: the domain errors of `smalab.backend.errors` mapped to their HTTP
status in one place, and the refusals that belong to HTTP itself (a missing token, a
body too large, the wrong media type, the operator lease). `install` puts one handler
per kind on the app; every error answers {"detail": "..."} in words."""

from __future__ import annotations

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from smalab.backend.errors import Conflict, InstrumentError, Invalid, NotFound, Unavailable
from smalab.backend.storage.errors import CorruptRunFile, StorageError, StorageFull
from smalab.backend.trajectories import TrajectoryError

TOO_MANY_DIGITS = "a number in the JSON has more than 4300 digits"

STATUS: dict[type[Exception], int] = {
    NotFound: 404,
    Conflict: 409,
    Invalid: 422,
    Unavailable: 503,
    CorruptRunFile: 422,
    StorageFull: 507,
    StorageError: 409,
    TrajectoryError: 422,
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


def validation_detail(exc: RequestValidationError) -> str:
    """A request's validation errors in one line: `field.path: message; ...`."""
    parts = []
    for err in exc.errors():
        loc = ".".join(str(p) for p in err.get("loc", ()) if p != "body") or "request"
        parts.append(f"{loc}: {err.get('msg', 'invalid')}")
    return "; ".join(parts)


async def _domain_error(_: Request, exc: Exception) -> JSONResponse:
    return JSONResponse({"detail": str(exc)}, status_code=status_of(exc))


async def _api_error(_: Request, exc: Exception) -> JSONResponse:
    status = exc.status if isinstance(exc, ApiError) else 500
    return JSONResponse({"detail": str(exc)}, status_code=status)


async def _validation_error(_: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, RequestValidationError)
    errors = [{k: v for k, v in e.items() if k in ("loc", "msg", "type")} for e in exc.errors()]
    return JSONResponse({"detail": validation_detail(exc), "errors": errors}, status_code=422)


async def _http_error(_: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, StarletteHTTPException)
    cause = exc.__cause__
    if exc.status_code == 400 and isinstance(cause, RecursionError | UnicodeDecodeError):
        # FastAPI's JSON body parsing fails as a bare 400; a body is invalid input (422), as on
        # the routes that parse their own (uploads.py)
        words = "JSON nested too deeply" if isinstance(cause, RecursionError) else "not UTF-8 text"
        return JSONResponse({"detail": f"request body: {words}"}, status_code=422)
    if exc.status_code == 400 and isinstance(cause, ValueError):
        # json.loads' int limit (a number of more than 4300 digits): a ValueError, not a
        # JSONDecodeError, so FastAPI answers it as a bare "error parsing the body"
        return JSONResponse({"detail": f"request body: {TOO_MANY_DIGITS}"}, status_code=422)
    return JSONResponse({"detail": str(exc.detail)}, status_code=exc.status_code)


def install(app: FastAPI) -> None:
    """Every error kind's handler on `app`."""
    for kind in (InstrumentError, StorageError, TrajectoryError):
        app.add_exception_handler(kind, _domain_error)
    app.add_exception_handler(ApiError, _api_error)
    app.add_exception_handler(RequestValidationError, _validation_error)
    app.add_exception_handler(StarletteHTTPException, _http_error)
