"""Calibration: the thermal identification job, the constitutive fit, and the versions of both."""

from __future__ import annotations

from fastapi import APIRouter, Depends
from fastapi import Path as PathParam
from fastapi.responses import FileResponse

from smalab.backend.api import schemas as s
from smalab.backend.api.deps import InstrumentDep, may_change, run_row
from smalab.backend.api.presenters import calibration_public, job_public
from smalab.backend.api.routers.params import RunId
from smalab.backend.errors import NotFound
from smalab.backend.instrument import Instrument
from smalab.backend.storage.index_rows import RunRow

router = APIRouter(tags=["calibration"])
Version = PathParam(ge=1, le=s.MAX_ID)


def job_row(inst: Instrument, rid: int) -> RunRow:
    run = run_row(inst, rid)
    if run.purpose != "calibration_thermal":
        raise NotFound(f"run {rid} is not a calibration job")
    return run


@router.post(
    "/api/calibration/thermal",
    response_model=s.CalibrationJobPublic,
    status_code=201,
    dependencies=[Depends(may_change)],
)
def post_thermal_calibration(body: s.ThermalCalibrationCreate, inst: InstrumentDep) -> s.CalibrationJobPublic:
    """Start the thermal identification: one open-loop run through the plan, fitted
    when it completes; the fit becomes the active calibration (a new version)."""
    run = inst.start_thermal_calibration(body.widths_ms, body.idle_s, body.hold_s, body.cool_s)
    return job_public(run)


@router.get("/api/calibration/jobs/{rid}", response_model=s.CalibrationJobPublic)
def get_calibration_job(inst: InstrumentDep, rid: int = RunId) -> s.CalibrationJobPublic:
    return job_public(job_row(inst, rid))


@router.post(
    "/api/calibration/jobs/{rid}/stop",
    response_model=s.CalibrationJobPublic,
    dependencies=[Depends(may_change)],
)
def stop_calibration_job(inst: InstrumentDep, rid: int = RunId) -> s.CalibrationJobPublic:
    job_row(inst, rid)
    inst.stop_run(rid)
    return job_public(job_row(inst, rid))


@router.post(
    "/api/calibration/constitutive",
    response_model=s.CalibrationPublic,
    status_code=201,
    dependencies=[Depends(may_change)],
)
def post_constitutive_calibration(
    body: s.ConstitutiveCalibrationCreate, inst: InstrumentDep
) -> s.CalibrationPublic:
    """Fit Tanaka and Liang-Rogers (Fig. 7) to a finished heating run with an encoder."""
    record = inst.calibrate_constitutive(body.run_id)
    return calibration_public(inst, int(record["version"]))


@router.get("/api/calibration", response_model=s.CalibrationPublic)
def get_calibration(inst: InstrumentDep) -> s.CalibrationPublic:
    """The calibration in use (version null: the rig file's own values)."""
    return calibration_public(inst, inst.calibration_version)


@router.put("/api/calibration", response_model=s.CalibrationPublic, dependencies=[Depends(may_change)])
def put_calibration(body: s.CalibrationActivate, inst: InstrumentDep) -> s.CalibrationPublic:
    """Use another version from the next run on (null: the rig file's own values)."""
    inst.activate_calibration(body.version)
    return calibration_public(inst, body.version)


@router.get("/api/calibration/versions", response_model=s.CalibrationsPublic)
def list_calibrations(inst: InstrumentDep) -> s.CalibrationsPublic:
    data = [calibration_public(inst, v) for v in inst.calibrations.versions()]
    return s.CalibrationsPublic(active=inst.calibration_version, data=data, count=len(data))


@router.get("/api/calibration/versions/{version}", response_model=s.CalibrationPublic)
def get_calibration_version(inst: InstrumentDep, version: int = Version) -> s.CalibrationPublic:
    return calibration_public(inst, version)


@router.get(
    "/api/calibration/versions/{version}/{name}",
    response_class=FileResponse,
    responses={200: {"content": {"image/png": {}}, "description": "a figure of the fit"}},
)
def get_calibration_figure(
    inst: InstrumentDep, version: int = Version, name: str = PathParam(pattern=r"^fig[0-9]+\.png$")
) -> FileResponse:
    record = inst.calibrations.get(version)
    if record is None or name not in record.get("figures", []):
        raise NotFound(f"calibration {version} has no figure {name}")
    return FileResponse(inst.calibrations.folder_for(version) / name, media_type="image/png")
