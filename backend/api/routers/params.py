"""Path parameters shared by the routers."""

from __future__ import annotations

from fastapi import Path as PathParam

from smalab.backend.api import schemas as s

RunId = PathParam(ge=1, le=s.MAX_ID, description="run id")
TrajId = PathParam(ge=1, le=s.MAX_ID, description="trajectory id")
