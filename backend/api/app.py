"""The FastAPI application: REST under /api, telemetry at /ws/telemetry, the 3D view at
/view/ (viser on loopback, proxied), the panel at /.

Errors are 4xx with {"detail": "..."} in words (`errors.py`); request bodies refuse
unknown fields; uploads over settings.max_upload_bytes get 413. The routes live in
`routers/`, one module per resource. The lifespan starts the instrument (and its loop
process) and the 3D view, puts them on `app.state.lab` (`state.Lab`), and stops them
with the app.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import AsyncIterator, Awaitable, Callable
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any

from fastapi import FastAPI, Request, Response
from fastapi.responses import HTMLResponse, JSONResponse
from fastapi.staticfiles import StaticFiles

from smalab.backend import __version__
from smalab.backend.api import errors
from smalab.backend.api import schemas as s
from smalab.backend.api.access import Access
from smalab.backend.api.guard import HostPolicy, SameOriginGuard
from smalab.backend.api.ratelimit import TokenBucket
from smalab.backend.api.routers import (
    calibration,
    gains,
    health,
    notes,
    runs,
    safety,
    telemetry_ws,
    testing,
    trajectories,
    tune,
    view,
)
from smalab.backend.api.state import Lab
from smalab.backend.api.telemetry import TelemetryHub
from smalab.backend.api.telemetry_batch import Sensing
from smalab.backend.api.viewproxy import ViewProxy
from smalab.backend.instrument import Instrument
from smalab.backend.settings import Settings
from smalab.backend.view3d import WireView

PANEL_DIR = Path(__file__).resolve().parents[2] / "frontend" / "dist"  # a checkout's, built by scripts/setup


def packaged_panel_dir() -> Path:
    """Where a wheel carries the built panel: smalab/panel (setup.py's build step puts it there)."""
    import smalab

    return Path(smalab.__file__).parent / "panel"


def default_panel_dir() -> Path:
    """The built panel: the installed package's own first, then the checkout's frontend/dist."""
    packaged = packaged_panel_dir()
    return packaged if (packaged / "index.html").exists() else PANEL_DIR


ERRORS: dict[int | str, dict[str, Any]] = {
    code: {"model": s.Message, "description": text}
    for code, text in (
        (401, "needs the bearer token (a server with a token: always when bound beyond loopback)"),
        (403, "not from the panel's own origin, or a change without a same-origin proof (docs/security.md)"),
        (404, "no such thing"),
        (409, "conflicts with the rig's state"),
        (413, "upload too large"),
        (415, "unsupported media type"),
        (422, "invalid input, explained in words"),
        (423, "another client holds control"),
        (429, "too many requests: try again shortly"),
    )
}


def create_app(settings: Settings) -> FastAPI:
    spec, settings = settings.rig_spec()  # a wrong rig file fails here, before anything starts

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        inst = Instrument(settings, spec)
        hub = TelemetryHub(
            inst.rig,
            inst.model_wire,
            lambda: Sensing(inst.sensing_wire, inst.sensing_param_sd),
            period_ticks=inst.per,
            joint_run=inst.joints.joint_run,
        )
        hub.bind(asyncio.get_running_loop())
        inst.subscribe(hub.listener)
        await asyncio.to_thread(inst.start)
        wire_view = WireView(  # on loopback only
            inst.rig, inst.model_wire, settings.viser_port, inst.joints.cannula, inst.joints.joint_run
        )
        await asyncio.to_thread(wire_view.start)
        inst.subscribe(wire_view.listener)
        assert wire_view.port is not None
        view_proxy = ViewProxy(wire_view.port, wire_view.proxy_secret)  # browsers: /view/ on this port
        limit = TokenBucket(settings.preview_per_s, settings.preview_burst, time.monotonic)
        app.state.lab = Lab(settings, inst, hub, Access(settings), wire_view, limit, view_proxy)
        try:
            yield
        finally:
            await view_proxy.aclose()
            await asyncio.to_thread(wire_view.stop)
            await asyncio.to_thread(inst.close)

    app = FastAPI(
        title="SMA Lab",
        version=__version__,
        description="Temperature-feedback control of shape-memory-alloy actuators (Ayvali & Desai 2013).",
        lifespan=lifespan,
        responses=ERRORS,
    )
    errors.install(app)

    @app.middleware("http")
    async def _limit_size(request: Request, call_next: Callable[[Request], Awaitable[Response]]) -> Response:
        length = request.headers.get("content-length")
        if length is not None:
            try:
                too_big = int(length) > settings.max_upload_bytes
            except ValueError:
                return JSONResponse({"detail": "Content-Length is not a number"}, status_code=400)
            if too_big:
                return JSONResponse(
                    {
                        "detail": f"upload of {length} bytes is over the "
                        f"{settings.max_upload_bytes} byte limit"
                    },
                    status_code=413,
                )
        return await call_next(request)

    # Outermost: a request from another web page is refused before anything reads it.
    app.add_middleware(SameOriginGuard, policy=HostPolicy(settings.host, settings.allowed_host_names))
    for module in (health, trajectories, runs, notes, view, gains, safety, calibration, telemetry_ws):
        app.include_router(module.router)
    app.include_router(tune.router)
    if settings.allow_test_commands:
        app.include_router(testing.router)
    mount_panel(app, settings.panel_dir or default_panel_dir())
    return app


def mount_panel(app: FastAPI, panel: Path) -> None:
    """The built panel at /, or a page saying how to build it."""
    if (panel / "index.html").exists():
        app.mount("/", StaticFiles(directory=panel, html=True), name="panel")
        return

    @app.get("/", include_in_schema=False)
    def no_panel() -> HTMLResponse:
        return HTMLResponse(
            "<h1>SMA Lab</h1><p>The panel is not built: run <code>./scripts/setup</code> "
            f"(it builds {panel}). The API is at <a href='/docs'>/docs</a>.</p>"
        )
