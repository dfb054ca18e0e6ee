"""A trajectory in a request: a JSON body, or a JSON or CSV file in the multipart field `file`.

The body is read under `settings.max_upload_bytes` (chunked uploads carry no
Content-Length, so the size middleware alone cannot refuse them), and a
multipart body is parsed from those same bytes by Starlette's form parser.
"""

from __future__ import annotations

import json
from collections.abc import AsyncGenerator
from pathlib import Path
from typing import Any

from fastapi import Request
from starlette.formparsers import MultiPartParser

from smalab.backend.api.errors import ApiError
from smalab.backend.errors import Invalid
from smalab.backend.trajectories import parse_csv

UPLOAD_BODY: dict[str, Any] = {
    "requestBody": {
        "required": True,
        "content": {
            "application/json": {
                "schema": {"type": "object"},
                "examples": {
                    "steps": {"value": {"kind": "steps", "steps": [{"T_C": 40, "hold_s": 50}]}},
                    "polynomial": {
                        "value": {
                            "kind": "polynomial",
                            "coefficients": [38, 0, 0.005],
                            "duration_s": 60,
                            "sample_s": 2,
                        }
                    },
                },
            },
            "multipart/form-data": {
                "schema": {
                    "type": "object",
                    "properties": {"file": {"type": "string", "format": "binary"}},
                    "required": ["file"],
                }
            },
        },
    }
}
"""The OpenAPI request body of the upload routes (they read the request themselves)."""


async def read_body(request: Request, max_bytes: int) -> bytes:
    """The whole body, refused with 413 as soon as it passes `max_bytes`."""
    body = bytearray()
    async for chunk in request.stream():
        body += chunk
        if len(body) > max_bytes:
            raise ApiError(413, f"upload is over the {max_bytes} byte limit")
    return bytes(body)


async def _once(data: bytes) -> AsyncGenerator[bytes, None]:
    yield data


async def spec_from(request: Request, max_bytes: int) -> dict[str, Any]:
    """The trajectory in a request, as the dict `smalab.backend.trajectories` validates."""
    ctype = request.headers.get("content-type", "")
    if ctype.startswith("application/json"):
        body = await read_body(request, max_bytes)
        try:
            spec = json.loads(body)
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise Invalid(f"body is not valid JSON: {exc}") from None
    elif ctype.startswith("multipart/form-data"):
        body = await read_body(request, max_bytes)
        try:
            form = await MultiPartParser(request.headers, _once(body), max_files=1, max_fields=4).parse()
        except Exception as exc:  # MultiPartException, or python-multipart's own errors
            raise Invalid(f"malformed multipart body: {exc}") from None
        upload = form.get("file")
        if upload is None or isinstance(upload, str):
            raise Invalid("multipart upload needs a file in the field 'file'")
        raw = await upload.read()
        await form.close()
        try:
            text = raw.decode("utf-8-sig")
        except UnicodeDecodeError:
            raise Invalid(f"{upload.filename}: not UTF-8 text") from None
        name = Path(upload.filename or "upload").stem
        if (upload.filename or "").lower().endswith(".csv") or text.lstrip().startswith("t_s"):
            spec = parse_csv(text, name=name).model_dump(exclude_none=True)
        else:
            try:
                spec = json.loads(text)
            except json.JSONDecodeError as exc:
                raise Invalid(f"{upload.filename}: not valid JSON: {exc.msg} at line {exc.lineno}") from None
    else:
        raise ApiError(415, "send the trajectory as application/json or multipart/form-data")
    if not isinstance(spec, dict):
        raise Invalid("a trajectory is a JSON object with a 'kind'")
    return spec
