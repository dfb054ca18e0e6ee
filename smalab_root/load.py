"""`smalab.load_run`: a run as an xarray Dataset, from its HDF5 file or from a server."""

from __future__ import annotations

import io
import re
from pathlib import Path

import xarray as xr

from smalab.backend.export import dataset

_RUN_URL = re.compile(r"/api/runs/\d+/?$")


def load_run(source: str | Path, *, token: str | None = None, timeout_s: float = 60.0) -> xr.Dataset:
    """A run as an `xarray.Dataset` (dimensions `time` and `wire`, units in each variable's
    attrs, the run's metadata and attributes in `ds.attrs`, its events as `events`).

    `source`: a run file's path, or a URL: the run's (`http://host:8000/api/runs/3`) or its
    file's (`.../api/runs/3/data.h5`); `token` for a server that asks for one (reading
    usually needs none). Raises CorruptRunFile, httpx.HTTPStatusError, ValueError."""
    text = str(source)
    if not text.startswith(("http://", "https://")):
        return dataset(Path(source))
    import httpx

    url = text.rstrip("/")
    if _RUN_URL.search(url + "/"):
        url += "/data.h5"
    elif not url.endswith("/data.h5"):
        raise ValueError(
            f"{text}: give a run's URL (.../api/runs/ID) or its file's (.../api/runs/ID/data.h5)"
        )
    headers = {"Authorization": f"Bearer {token}"} if token else {}
    reply = httpx.get(url, headers=headers, timeout=timeout_s, follow_redirects=True)
    reply.raise_for_status()
    return dataset(io.BytesIO(reply.content))
