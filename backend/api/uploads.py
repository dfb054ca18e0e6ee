"""A trajectory in a request: a JSON body, or a JSON or CSV file in the multipart field `file`.

The body is read under `settings.max_upload_bytes` (chunked uploads carry no
Content-Length, so the size middleware alone cannot refuse them); decoding
runs off the event loop, with caps on a CSV's rows and the stored spec's size.
"""

from __future__ import annotations

import asyncio
import io
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fastapi import Request
from python_multipart import parse_form
from python_multipart.multipart import Field as FormField
from python_multipart.multipart import File

from smalab.backend.api.errors import TOO_MANY_DIGITS, ApiError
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


@dataclass(frozen=True)
class UploadLimits:
    """What an upload may hold (settings: max_upload_bytes, max_upload_rows, max_trajectory_bytes)."""

    body_bytes: int
    csv_rows: int
    spec_bytes: int


async def read_body(request: Request, max_bytes: int) -> bytes:
    """The whole body, refused with 413 as soon as it passes `max_bytes`."""
    body = bytearray()
    async for chunk in request.stream():
        body += chunk
        if len(body) > max_bytes:
            raise ApiError(413, f"upload is over the {max_bytes} byte limit")
    return bytes(body)


async def spec_from(request: Request, limits: UploadLimits) -> dict[str, Any]:
    """The trajectory in a request, as the dict `smalab.backend.trajectories` validates.

    Only the reading happens on the event loop; decoding (JSON, multipart, CSV) runs in
    a worker thread, so a large upload never pauses telemetry."""
    ctype = request.headers.get("content-type", "")
    if not ctype.startswith(("application/json", "multipart/form-data")):
        raise ApiError(415, "send the trajectory as application/json or multipart/form-data")
    body = await read_body(request, limits.body_bytes)
    return await asyncio.to_thread(decode, ctype, body, limits)


def decode(ctype: str, body: bytes, limits: UploadLimits) -> dict[str, Any]:
    """The trajectory spec in a request body of content type `ctype` (blocking: call in a thread)."""
    if ctype.startswith("application/json"):
        spec = _json(body, "body")
    else:
        filename, raw = _multipart_file(ctype, body)
        try:
            text = raw.decode("utf-8-sig")
        except UnicodeDecodeError:
            raise Invalid(f"{filename}: not UTF-8 text") from None
        if filename.lower().endswith(".csv") or text.lstrip().startswith("t_s"):
            rows = sum(1 for line in text.splitlines() if line.strip()) - 1
            if rows > limits.csv_rows:
                raise Invalid(f"{filename}: {rows} data rows; the limit is {limits.csv_rows}")
            spec = parse_csv(text, name=Path(filename).stem).model_dump(exclude_none=True)
        else:
            spec = _json(raw, filename)
    if not isinstance(spec, dict):
        raise Invalid("a trajectory is a JSON object with a 'kind'")
    size = len(json.dumps(spec))
    if size > limits.spec_bytes:
        raise Invalid(f"the trajectory is {size} bytes as JSON; the limit is {limits.spec_bytes}")
    return spec


def _json(raw: bytes, what: str) -> Any:
    try:
        return json.loads(raw)
    except json.JSONDecodeError as exc:
        raise Invalid(f"{what}: not valid JSON: {exc.msg} at line {exc.lineno}") from None
    except UnicodeDecodeError as exc:
        raise Invalid(f"{what}: not valid JSON: {exc}") from None
    except RecursionError:
        raise Invalid(f"{what}: JSON nested too deeply") from None
    except ValueError:  # Python's int limit: a number of more than 4300 digits
        raise Invalid(f"{what}: {TOO_MANY_DIGITS}") from None


def _multipart_file(ctype: str, body: bytes) -> tuple[str, bytes]:
    """The file in the multipart field `file`: its name and bytes (python-multipart's parser)."""
    files: list[File] = []
    fields: list[FormField] = []
    try:
        parse_form(
            {"Content-Type": ctype.encode("latin-1"), "Content-Length": str(len(body)).encode()},
            io.BytesIO(body),
            fields.append,
            files.append,
        )
    except Exception as exc:  # python-multipart's FormParserError and its kinds, or a bad header
        raise Invalid(f"malformed multipart body: {exc}") from None
    chosen = [f for f in files if f.field_name == b"file"]
    if len(files) > 1 or len(fields) > 4:
        raise Invalid("malformed multipart body: one file (the field 'file') and at most 4 fields")
    if not chosen:
        raise Invalid("multipart upload needs a file in the field 'file'")
    upload = chosen[0]
    upload.file_object.seek(0)
    raw = upload.file_object.read()
    upload.close()
    return (upload.file_name or b"upload").decode("utf-8", "replace"), raw
