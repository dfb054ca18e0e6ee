"""The FastAPI application: REST under /api, telemetry at /ws/telemetry.

Errors are 4xx with {"detail": "..."} in words; request bodies refuse unknown
fields; uploads over settings.max_upload_bytes get 413. The lifespan starts
the instrument (and its loop process) and stops it with the app.
"""

from __future__ import annotations

import asyncio
import io
import json
import time
from collections.abc import AsyncIterator, Awaitable, Callable
from contextlib import asynccontextmanager
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import numpy as np
from fastapi import Depends, FastAPI, Request, Response, WebSocket
from fastapi import Path as PathParam
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse
from fastapi.staticfiles import StaticFiles
from starlette.exceptions import HTTPException as StarletteHTTPException

from smalab.backend import __version__
from smalab.backend.api import schemas as s
from smalab.backend.api.access import LEASE_HEADER, Access
from smalab.backend.api.errors import ApiError, status_of
from smalab.backend.api.telemetry import Sensing, StatusMessage, TelemetryHub
from smalab.backend.control.model import ModelGains
from smalab.backend.control.paper import PaperGains
from smalab.backend.errors import InstrumentError, Invalid, NotFound
from smalab.backend.instrument import Instrument
from smalab.backend.loop.messages import Stall
from smalab.backend.settings import Settings
from smalab.backend.storage import runfile
from smalab.backend.storage.errors import StorageError
from smalab.backend.storage.index import RunRow, TrajectoryRow
from smalab.backend.trajectories import (
    QUASI_STATIC_HEATING_RATE,
    QUASI_STATIC_STRAIN_RATE,
    Sampled,
    TrajectoryError,
    parse_csv,
)
from smalab.backend.view3d import WireView

PREVIEW_POINTS = 2000
PANEL_DIR = Path(__file__).resolve().parents[2] / "frontend" / "dist"  # built by scripts/setup
RunId = PathParam(ge=1, le=s.MAX_ID, description="run id")
TrajId = PathParam(ge=1, le=s.MAX_ID, description="trajectory id")

ERRORS: dict[int | str, dict[str, Any]] = {
    code: {"model": s.Message, "description": text}
    for code, text in (
        (401, "needs the bearer token (server bound beyond loopback)"),
        (404, "no such thing"),
        (409, "conflicts with the rig's state"),
        (413, "upload too large"),
        (415, "unsupported media type"),
        (422, "invalid input, explained in words"),
        (423, "another client holds control"),
    )
}


def _detail(exc: RequestValidationError) -> str:
    parts = []
    for err in exc.errors():
        loc = ".".join(str(p) for p in err.get("loc", ()) if p != "body") or "request"
        parts.append(f"{loc}: {err.get('msg', 'invalid')}")
    return "; ".join(parts)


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


def create_app(settings: Settings) -> FastAPI:
    state: dict[str, Any] = {}
    spec, settings = settings.rig_spec()  # a wrong rig file fails here, before anything starts

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        inst = Instrument(settings, spec)
        hub = TelemetryHub(
            inst.rig,
            inst.model_wire,
            lambda: Sensing(inst.sensing_wire, inst.sensing_param_sd),
            period_ticks=inst.per,
        )
        hub.bind(asyncio.get_running_loop())
        inst.subscribe(hub.listener)
        await asyncio.to_thread(inst.start)
        view = WireView(inst.rig, inst.model_wire, settings.host, settings.viser_port)
        await asyncio.to_thread(view.start)
        inst.subscribe(view.listener)
        state.update(instrument=inst, hub=hub, access=Access(settings), view=view)
        try:
            yield
        finally:
            await asyncio.to_thread(view.stop)
            await asyncio.to_thread(inst.close)

    app = FastAPI(
        title="SMA Lab",
        version=__version__,
        description="Temperature-feedback control of shape-memory-alloy actuators (Ayvali & Desai 2013).",
        lifespan=lifespan,
        responses=ERRORS,
    )

    def inst() -> Instrument:
        return state["instrument"]  # type: ignore[no-any-return]

    def access() -> Access:
        return state["access"]  # type: ignore[no-any-return]

    def may_change(request: Request) -> None:
        access().check_token(request)
        access().check_lease(request)

    # -- errors ----------------------------------------------------------
    @app.exception_handler(InstrumentError)
    async def _instrument_error(_: Request, exc: InstrumentError) -> JSONResponse:
        return JSONResponse({"detail": str(exc)}, status_code=status_of(exc))

    @app.exception_handler(StorageError)
    async def _storage_error(_: Request, exc: StorageError) -> JSONResponse:
        return JSONResponse({"detail": str(exc)}, status_code=status_of(exc))

    @app.exception_handler(ApiError)
    async def _api_error(_: Request, exc: ApiError) -> JSONResponse:
        return JSONResponse({"detail": str(exc)}, status_code=exc.status)

    @app.exception_handler(TrajectoryError)
    async def _trajectory_error(_: Request, exc: TrajectoryError) -> JSONResponse:
        return JSONResponse({"detail": str(exc)}, status_code=422)

    @app.exception_handler(RequestValidationError)
    async def _validation_error(_: Request, exc: RequestValidationError) -> JSONResponse:
        errors = [{k: v for k, v in e.items() if k in ("loc", "msg", "type")} for e in exc.errors()]
        return JSONResponse({"detail": _detail(exc), "errors": errors}, status_code=422)

    @app.exception_handler(StarletteHTTPException)
    async def _http_error(_: Request, exc: StarletteHTTPException) -> JSONResponse:
        return JSONResponse({"detail": str(exc.detail)}, status_code=exc.status_code)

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

    async def read_body(request: Request) -> bytes:
        body = bytearray()
        async for chunk in request.stream():
            body += chunk
            if len(body) > settings.max_upload_bytes:
                raise ApiError(413, f"upload is over the {settings.max_upload_bytes} byte limit")
        return bytes(body)

    # -- health ----------------------------------------------------------------
    def health() -> s.HealthPublic:
        h = inst().health()
        lease = access().lease()
        h["lease"] = None
        h["viser_url"] = state["view"].url if "view" in state else None
        if lease is not None:
            h["lease"] = {"holder": lease.holder, "expires_in_s": max(lease.expires - time.monotonic(), 0.0)}
        return s.HealthPublic(**h)

    @app.get("/api/health", response_model=s.HealthPublic, tags=["status"])
    def get_health() -> s.HealthPublic:
        """Status, driver, safety state and the loop's timing."""
        return health()

    # -- trajectories ---------------------------------------------------------------
    def traj_public(row: TrajectoryRow, sampled: Sampled) -> s.TrajectoryPublic:
        step = max(1, len(sampled.t_s) // PREVIEW_POINTS)
        t = sampled.t_s[::step]
        T = sampled.T_C[::step] if len(sampled.T_C) else np.zeros(0)
        if len(sampled.T_C):  # the hold to the end, so a plot shows the last sample's span
            t = np.append(t, sampled.duration_s)
            T = np.append(T, sampled.T_C[-1])
        strain = None
        if sampled.strain is not None:
            strain = np.append(sampled.strain[::step], sampled.strain[-1]).tolist()
        return s.TrajectoryPublic(
            id=row.id,
            created_s=row.created_s,
            name=row.name,
            kind=row.kind,
            duration_s=row.duration_s,
            spec=row.spec,
            preview=s.Preview(t_s=t.tolist(), T_C=T.tolist(), strain=strain),
            warnings=list(sampled.warnings),
        )

    async def spec_from(request: Request) -> dict[str, Any]:
        """The trajectory in a request: JSON body, or a JSON/CSV file in multipart `file`."""
        ctype = request.headers.get("content-type", "")
        if ctype.startswith("application/json"):
            body = await read_body(request)
            try:
                spec = json.loads(body)
            except (json.JSONDecodeError, UnicodeDecodeError) as exc:
                raise Invalid(f"body is not valid JSON: {exc}") from None
        elif ctype.startswith("multipart/form-data"):
            # Read under the size limit (chunked uploads carry no length), then let
            # Starlette parse the form from the same bytes: it reads request._body.
            request._body = await read_body(request)
            try:
                form = await request.form(max_files=1, max_fields=4)
            except Exception as exc:
                raise Invalid(f"malformed multipart body: {exc}") from None
            upload = form.get("file")
            if upload is None or isinstance(upload, str):
                raise Invalid("multipart upload needs a file in the field 'file'")
            raw = await upload.read()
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
                    raise Invalid(
                        f"{upload.filename}: not valid JSON: {exc.msg} at line {exc.lineno}"
                    ) from None
        else:
            raise ApiError(415, "send the trajectory as application/json or multipart/form-data")
        if not isinstance(spec, dict):
            raise Invalid("a trajectory is a JSON object with a 'kind'")
        return spec

    @app.post(
        "/api/trajectories",
        response_model=s.TrajectoryPublic,
        status_code=201,
        tags=["trajectories"],
        dependencies=[Depends(may_change)],
        openapi_extra=UPLOAD_BODY,
    )
    async def post_trajectory(request: Request) -> s.TrajectoryPublic:
        """Upload a trajectory: its JSON as the body, or a JSON or CSV file as the
        multipart field `file` (CSV header `t_s,T_C` or `t_s,strain`)."""
        spec = await spec_from(request)
        row, sampled = await asyncio.to_thread(inst().add_trajectory, spec)
        return traj_public(row, sampled)

    @app.post(
        "/api/trajectories/preview",
        response_model=s.TrajectoryPreview,
        tags=["trajectories"],
        openapi_extra=UPLOAD_BODY,
    )
    async def preview_trajectory(request: Request) -> s.TrajectoryPreview:
        """Validate and sample a trajectory without storing it (the panel's editor)."""
        spec = await spec_from(request)
        traj, sampled = await asyncio.to_thread(inst().check_trajectory, spec)
        pub = traj_public(
            TrajectoryRow(
                0, 0.0, traj.name, traj.kind, sampled.duration_s, traj.model_dump(exclude_none=True)
            ),
            sampled,
        )
        return s.TrajectoryPreview(**pub.model_dump(exclude={"id", "created_s"}))

    @app.get("/api/rig", response_model=s.RigPublic, tags=["status"])
    def get_rig() -> s.RigPublic:
        """What the rig is and what trajectories it takes: the limits the panel draws."""
        i = inst()
        spec = i.spec
        return s.RigPublic(
            name=spec.name,
            driver=spec.driver,
            source=spec.source,
            device=spec.device,
            dry_run=spec.serial is not None and not spec.serial.armed,
            wire_names=[w.name or f"wire {k}" for k, w in enumerate(spec.file.wires)],
            n_wires=i.rig.n_wires,
            ambient_C=i.limits.ambient_C,
            max_temperature_C=i.limits.max_temperature_C,
            a2_per_s=i.limits.a2_per_s,
            period_ms=settings.period_ms,
            tick_s=i.rig.tick_s,
            quasi_static_C_per_s=QUASI_STATIC_HEATING_RATE,
            quasi_static_strain_per_s=QUASI_STATIC_STRAIN_RATE,
            eps_L=i.model_wire.eps_L,
            wire_length_mm=i.model_wire.length_cm * 10,
            wire_diameter_mm=i.model_wire.d_cm * 10,
            arc_radius_mm=i.model_wire.r0_cm * 10,
        )

    @app.get("/api/trajectories", response_model=s.TrajectoriesPublic, tags=["trajectories"])
    def list_trajectories() -> s.TrajectoriesPublic:
        rows = inst().index.trajectories()
        data = [traj_public(r, inst().sampled(r)) for r in rows]
        return s.TrajectoriesPublic(data=data, count=len(data))

    def get_traj_row(tid: int) -> TrajectoryRow:
        row = inst().index.trajectory(tid)
        if row is None:
            raise NotFound(f"no trajectory {tid}")
        return row

    @app.get("/api/trajectories/{tid}", response_model=s.TrajectoryPublic, tags=["trajectories"])
    def get_trajectory(tid: int = TrajId) -> s.TrajectoryPublic:
        row = get_traj_row(tid)
        return traj_public(row, inst().sampled(row))

    @app.delete(
        "/api/trajectories/{tid}", status_code=204, tags=["trajectories"], dependencies=[Depends(may_change)]
    )
    def delete_trajectory(tid: int = TrajId) -> Response:
        if not inst().index.delete_trajectory(tid):
            raise NotFound(f"no trajectory {tid}")
        return Response(status_code=204)

    # -- runs ------------------------------------------------------------------
    def run_public(run: RunRow) -> s.RunPublic:
        return s.RunPublic(
            **{k: v for k, v in asdict(run).items() if k not in ("path", "job")},
            links=s.RunLinks(csv=f"/api/runs/{run.id}/data.csv", h5=f"/api/runs/{run.id}/data.h5"),
        )

    def merged(update: s.GainsUpdate | None) -> tuple[PaperGains, ModelGains]:
        paper, model = inst().paper_gains, inst().model_gains
        if update is not None:
            if update.paper is not None:
                paper = replace(paper, **update.paper.model_dump(exclude_none=True))
            if update.model is not None:
                model = replace(model, **update.model.model_dump(exclude_none=True))
        return paper, model

    @app.post(
        "/api/runs",
        response_model=s.RunPublic,
        status_code=201,
        tags=["runs"],
        dependencies=[Depends(may_change)],
    )
    def post_run(body: s.RunCreate) -> s.RunPublic:
        """Start a run (or queue it behind the one running)."""
        paper, model = merged(body.gains)
        run = inst().create_run(body.trajectory_id, body.controller, paper, model, body.seed, body.preheat)
        return run_public(run)

    @app.get("/api/runs", response_model=s.RunsPublic, tags=["runs"])
    def list_runs() -> s.RunsPublic:
        data = [run_public(r) for r in inst().index.runs()]
        return s.RunsPublic(data=data, count=len(data))

    def get_run_row(rid: int) -> RunRow:
        run = inst().index.run(rid)
        if run is None:
            raise NotFound(f"no run {rid}")
        return run

    @app.get("/api/runs/{rid}", response_model=s.RunPublic, tags=["runs"])
    def get_run(rid: int = RunId) -> s.RunPublic:
        return run_public(get_run_row(rid))

    @app.post(
        "/api/runs/{rid}/stop", response_model=s.RunPublic, tags=["runs"], dependencies=[Depends(may_change)]
    )
    def stop_run(rid: int = RunId) -> s.RunPublic:
        return run_public(inst().stop_run(rid))

    @app.get(
        "/api/runs/{rid}/data.csv",
        tags=["runs"],
        response_class=Response,
        responses={200: {"content": {"text/csv": {}}, "description": "one row per tick"}},
    )
    def run_csv(rid: int = RunId) -> Response:
        """One row per tick, the columns of `smalab simulate --csv`."""
        run = get_run_row(rid)
        text = inst().run_table(run).csv_text()
        return Response(
            text,
            media_type="text/csv",
            headers={"Content-Disposition": f'attachment; filename="run-{rid}.csv"'},
        )

    @app.get(
        "/api/runs/{rid}/data.h5",
        tags=["runs"],
        response_class=Response,
        responses={200: {"content": {"application/x-hdf5": {}}, "description": "the run's HDF5 file"}},
    )
    def run_h5(rid: int = RunId) -> Response:
        run = get_run_row(rid)
        path = Path(run.path)
        if not path.exists():
            raise NotFound(f"run {rid} has no data yet")
        name = f"run-{rid}.h5"
        if run.state != "running":
            return FileResponse(path, media_type="application/x-hdf5", filename=name)
        # Still being written: a consistent snapshot of what is there so far.
        attrs, cols, events = runfile.read(path)
        buf = io.BytesIO()
        runfile.write_plain(buf, {**attrs, "state": "running (snapshot)"}, cols, events)
        return Response(
            buf.getvalue(),
            media_type="application/x-hdf5",
            headers={"Content-Disposition": f'attachment; filename="{name}"'},
        )

    @app.post(
        "/api/runs/{rid}/replay",
        response_model=s.ViewPublic,
        status_code=202,
        tags=["runs", "view"],
    )
    def replay_run(body: s.ReplayRequest, rid: int = RunId) -> s.ViewPublic:
        """Play a stored run into the 3D view (watching only: changes nothing on the rig)."""
        run = get_run_row(rid)
        table = inst().run_table(run)
        state["view"].replay(rid, table, body.speed)
        return s.ViewPublic(**state["view"].snapshot())

    @app.get("/api/view", response_model=s.ViewPublic, tags=["view"])
    def get_view() -> s.ViewPublic:
        """What the 3D view last drew, read from its scene handles."""
        return s.ViewPublic(**state["view"].snapshot())

    # -- gains ---------------------------------------------------------------------
    def gains_public() -> s.GainsPublic:
        return s.GainsPublic(
            paper=s.PaperGainsPublic(**asdict(inst().paper_gains)),
            model=s.ModelGainsPublic(**asdict(inst().model_gains)),
        )

    @app.get("/api/gains", response_model=s.GainsPublic, tags=["gains"])
    def get_gains() -> s.GainsPublic:
        """The gains in force (the paper's preset by default)."""
        return gains_public()

    @app.patch("/api/gains", response_model=s.GainsPublic, tags=["gains"], dependencies=[Depends(may_change)])
    def patch_gains(body: s.GainsUpdate) -> s.GainsPublic:
        """Change gains live; they apply at the next PWM period and go in the run's file."""
        paper, model = merged(body)
        inst().set_gains(paper, model)
        return gains_public()

    # -- safety -------------------------------------------------------------------------
    def safety_public() -> s.SafetyPublic:
        return health().safety

    @app.post("/api/estop", response_model=s.SafetyAction, tags=["safety"])
    def estop(request: Request) -> s.SafetyAction:
        """Every output off now, latched until reset. Open to every client, always."""
        inst().estop("api")
        return s.SafetyAction(
            detail="emergency stop sent: outputs off within one tick", safety=safety_public()
        )

    @app.post(
        "/api/reset", response_model=s.SafetyAction, tags=["safety"], dependencies=[Depends(may_change)]
    )
    def reset() -> s.SafetyAction:
        """Clear a latched trip (refused while the cause remains)."""
        inst().reset()
        return s.SafetyAction(detail="reset sent", safety=safety_public())

    # -- lease ----------------------------------------------------------------------------
    @app.post("/api/lease", response_model=s.LeaseGranted, tags=["control"])
    def take_lease(body: s.LeaseCreate, request: Request) -> s.LeaseGranted:
        """Take (or renew, with your X-Lease header) the operator lease."""
        access().check_token(request)
        lease = access().acquire(body.holder, request.headers.get(LEASE_HEADER))
        return s.LeaseGranted(
            holder=lease.holder, token=lease.token, expires_in_s=lease.expires - time.monotonic()
        )

    @app.delete("/api/lease", status_code=204, tags=["control"])
    def release_lease(request: Request) -> Response:
        access().check_token(request)
        access().release(request.headers.get(LEASE_HEADER))
        return Response(status_code=204)

    # -- calibration ------------------------------------------------------
    def job_public(run: RunRow) -> s.CalibrationJobPublic:
        job = run.job or {}
        state = job.get("state", "queued")
        if state == "queued" and run.state == "running":
            state = "running"
        return s.CalibrationJobPublic(
            run_id=run.id,
            state=state,
            progress=run.progress,
            duration_s=run.duration_s,
            version=job.get("version"),
            error=job.get("error"),
            segments=job.get("segments", []),
        )

    def calibration_public(version: int | None) -> s.CalibrationPublic:
        i = inst()
        record = i.calibrations.get(version) if version is not None else None
        if version is not None and record is None:
            raise NotFound(f"no calibration version {version}")
        rec = record or {}
        figures = {n: f"/api/calibration/versions/{version}/{n}" for n in rec.get("figures", [])}
        return s.CalibrationPublic(
            version=version,
            active=version == i.calibration_version,
            created_s=rec.get("created_s"),
            parent_version=rec.get("parent_version"),
            thermal=rec.get("thermal"),
            constitutive=rec.get("constitutive"),
            figures=figures,
        )

    @app.post(
        "/api/calibration/thermal",
        response_model=s.CalibrationJobPublic,
        status_code=201,
        tags=["calibration"],
        dependencies=[Depends(may_change)],
    )
    def post_thermal_calibration(body: s.ThermalCalibrationCreate) -> s.CalibrationJobPublic:
        """Start the thermal identification: one open-loop run through the plan, fitted
        when it completes; the fit becomes the active calibration (a new version)."""
        run = inst().start_thermal_calibration(body.widths_ms, body.idle_s, body.hold_s, body.cool_s)
        return job_public(run)

    def get_job_row(rid: int) -> RunRow:
        run = get_run_row(rid)
        if run.purpose != "calibration_thermal":
            raise NotFound(f"run {rid} is not a calibration job")
        return run

    @app.get("/api/calibration/jobs/{rid}", response_model=s.CalibrationJobPublic, tags=["calibration"])
    def get_calibration_job(rid: int = RunId) -> s.CalibrationJobPublic:
        return job_public(get_job_row(rid))

    @app.post(
        "/api/calibration/jobs/{rid}/stop",
        response_model=s.CalibrationJobPublic,
        tags=["calibration"],
        dependencies=[Depends(may_change)],
    )
    def stop_calibration_job(rid: int = RunId) -> s.CalibrationJobPublic:
        get_job_row(rid)
        inst().stop_run(rid)
        return job_public(get_job_row(rid))

    @app.post(
        "/api/calibration/constitutive",
        response_model=s.CalibrationPublic,
        status_code=201,
        tags=["calibration"],
        dependencies=[Depends(may_change)],
    )
    def post_constitutive_calibration(body: s.ConstitutiveCalibrationCreate) -> s.CalibrationPublic:
        """Fit Tanaka and Liang-Rogers (Fig. 7) to a finished heating run with an encoder."""
        record = inst().calibrate_constitutive(body.run_id)
        return calibration_public(int(record["version"]))

    @app.get("/api/calibration", response_model=s.CalibrationPublic, tags=["calibration"])
    def get_calibration() -> s.CalibrationPublic:
        """The calibration in use (version null: the rig file's own values)."""
        return calibration_public(inst().calibration_version)

    @app.put(
        "/api/calibration",
        response_model=s.CalibrationPublic,
        tags=["calibration"],
        dependencies=[Depends(may_change)],
    )
    def put_calibration(body: s.CalibrationActivate) -> s.CalibrationPublic:
        """Use another version from the next run on (null: the rig file's own values)."""
        inst().activate_calibration(body.version)
        return calibration_public(body.version)

    @app.get("/api/calibration/versions", response_model=s.CalibrationsPublic, tags=["calibration"])
    def list_calibrations() -> s.CalibrationsPublic:
        i = inst()
        data = [calibration_public(v) for v in i.calibrations.versions()]
        return s.CalibrationsPublic(active=i.calibration_version, data=data, count=len(data))

    @app.get("/api/calibration/versions/{version}", response_model=s.CalibrationPublic, tags=["calibration"])
    def get_calibration_version(version: int = PathParam(ge=1, le=s.MAX_ID)) -> s.CalibrationPublic:
        return calibration_public(version)

    @app.get(
        "/api/calibration/versions/{version}/{name}",
        tags=["calibration"],
        response_class=FileResponse,
        responses={200: {"content": {"image/png": {}}, "description": "a figure of the fit"}},
    )
    def get_calibration_figure(
        version: int = PathParam(ge=1, le=s.MAX_ID), name: str = PathParam(pattern=r"^fig[0-9]+\.png$")
    ) -> FileResponse:
        record = inst().calibrations.get(version)
        if record is None or name not in record.get("figures", []):
            raise NotFound(f"calibration {version} has no figure {name}")
        return FileResponse(inst().calibrations.folder_for(version) / name, media_type="image/png")

    if settings.allow_test_commands:

        @app.post("/api/test/stall", include_in_schema=False)
        def stall(body: s.StallRequest) -> s.Message:
            """Tests only: block the loop for `ms` (to exercise the watchdog)."""
            inst().send(Stall(body.ms))
            return s.Message(detail=f"loop stalled for {body.ms:g} ms")

    # -- telemetry -------------------------------------------------------------------------
    @app.websocket("/ws/telemetry")
    async def ws_telemetry(ws: WebSocket) -> None:
        """Typed messages (docs/api.md): status on connect, then telemetry batches
        about 50 times a second carrying every tick, run events, safety events."""
        await ws.accept()
        hello = StatusMessage(health=health().model_dump(mode="json"))
        await state["hub"].serve(ws, hello)

    panel = settings.panel_dir or PANEL_DIR
    if (panel / "index.html").exists():
        app.mount("/", StaticFiles(directory=panel, html=True), name="panel")
    else:

        @app.get("/", include_in_schema=False)
        def no_panel() -> HTMLResponse:
            return HTMLResponse(
                "<h1>SMA Lab</h1><p>The panel is not built: run <code>./scripts/setup</code> "
                f"(it builds {panel}). The API is at <a href='/docs'>/docs</a>.</p>"
            )

    return app
