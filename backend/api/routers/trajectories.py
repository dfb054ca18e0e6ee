"""Trajectories: upload (JSON or a JSON/CSV file), preview without storing, list, read, delete."""

from __future__ import annotations

import asyncio
from typing import Any

from fastapi import APIRouter, Depends, Request, Response

from smalab.backend.api import schemas as s
from smalab.backend.api.deps import InstrumentDep, LabDep, may_change, may_compute, trajectory_row
from smalab.backend.api.errors import ApiError
from smalab.backend.api.presenters import trajectory_public, trajectory_summary
from smalab.backend.api.routers.params import TrajId
from smalab.backend.api.state import Lab
from smalab.backend.api.uploads import UPLOAD_BODY, UploadLimits, spec_from
from smalab.backend.errors import NotFound
from smalab.backend.instrument.heating_plans import PLANNING
from smalab.backend.instrument.joint_runs import is_angle_spec
from smalab.backend.planning.angle_trajectory import SampledAngle
from smalab.backend.storage.index_rows import TrajectoryRow
from smalab.backend.trajectories import check_duration, parse_json

router = APIRouter(tags=["trajectories"])


def upload_limits(lab: Lab) -> UploadLimits:
    st = lab.settings
    return UploadLimits(st.max_upload_bytes, st.max_upload_rows, st.max_trajectory_bytes)


def checked(lab: Lab, spec: dict[str, Any]) -> None:
    """Refuse a trajectory whose total duration is not finite or over settings.max_trajectory_s."""
    check_duration(parse_json(spec), lab.settings.max_trajectory_s)


@router.post(
    "/api/trajectories",
    response_model=s.TrajectoryPublic,
    status_code=201,
    dependencies=[Depends(may_change)],
    openapi_extra=UPLOAD_BODY,
)
async def post_trajectory(request: Request, lab: LabDep) -> s.TrajectoryPublic:
    """Upload a trajectory: its JSON as the body, or a JSON or CSV file as the
    multipart field `file` (CSV header `t_s,T_C` or `t_s,strain`). On a rig with
    joints also a joint-angle trajectory (`"variable": "angle_deg"` with `"joint"`,
    or `{"joints": [...]}`); refused in words on a rig without."""
    spec = await spec_from(request, upload_limits(lab))
    if is_angle_spec(spec):
        row, angles = await asyncio.to_thread(
            lab.instrument.joints.add_trajectory, spec, lab.settings.max_trajectory_s
        )
        return angle_public(row, angles)
    await asyncio.to_thread(checked, lab, spec)
    row, sampled = await asyncio.to_thread(lab.instrument.add_trajectory, spec)
    return trajectory_public(row, sampled)


@router.post("/api/trajectories/preview", response_model=s.TrajectoryPreview, openapi_extra=UPLOAD_BODY)
async def preview_trajectory(request: Request, lab: LabDep) -> s.TrajectoryPreview:
    """Validate and sample a trajectory without storing it (the panel's editor)."""
    wait_s = lab.preview_limit.take(request.client.host if request.client else "")
    if wait_s > 0:
        raise ApiError(429, f"too many previews: try again in {wait_s:.1f} s")
    spec = await spec_from(request, upload_limits(lab))
    if is_angle_spec(spec):  # a joint rig's joint-angle trajectory: its angles (the plan: POST /api/plans)
        angles = await asyncio.to_thread(
            lab.instrument.joints.check_trajectory, spec, lab.settings.max_trajectory_s
        )
        row = TrajectoryRow(0, 0.0, None, "angle", max(a.duration_s for a in angles), spec)
        pub = angle_public(row, angles)
        return s.TrajectoryPreview(**pub.model_dump(exclude={"id", "created_s"}))
    await asyncio.to_thread(checked, lab, spec)
    traj, sampled = await asyncio.to_thread(lab.instrument.check_trajectory, spec)
    pub = trajectory_public(
        TrajectoryRow(0, 0.0, traj.name, traj.kind, sampled.duration_s, traj.model_dump(exclude_none=True)),
        sampled,
    )
    return s.TrajectoryPreview(**pub.model_dump(exclude={"id", "created_s"}))


# POST /api/plans: one at a time, and not while a planned run's heating plan is being made
# (the one lock server-wide, backend/instrument/heating_plans.py).


@router.post("/api/plans", response_model=s.PlanPublic, dependencies=[Depends(may_compute)])
async def post_plan(body: s.JointRunCreate, request: Request, lab: LabDep) -> s.PlanPublic:
    """The plan of a joint-angle trajectory on this rig's joints, stored nowhere: each wire's
    program, the switches, the cooling waits, the execution time and the warnings. One the
    joints cannot follow is a 422 with `detail` (the reason), `t_s` and `nearest` (the plan of
    the nearest feasible version: accept it with `"stretch": true`, or null). A `tip_path`
    (waypoints in mm) is solved for the joints' angles first; a waypoint out of reach is a 422
    naming it (`waypoint`, `t_s`) and the nearest point the tip gets to."""
    wait_s = lab.preview_limit.take(request.client.host if request.client else "")  # as the previews
    if wait_s > 0:
        raise ApiError(429, f"too many plans: try again in {wait_s:.1f} s")
    joints = lab.instrument.joints
    # One plan at a time: a long trajectory plans for minutes of CPU (about 7 ms per second of
    # it, measured), and the threads it would hold are the ones notes, previews and run checks use.
    if not PLANNING.acquire(blocking=False):
        raise ApiError(503, "another plan is being computed on this server: try again when it is done")

    def plan() -> dict[str, Any]:
        try:  # released by the thread: a request cancelled meanwhile does not free it early
            req = joints.request(
                body.trajectory, body.trajectory_id, body.rule, body.early_C, body.stretch, body.tip_path
            )
            return joints.preview(req)
        finally:
            PLANNING.release()

    return s.PlanPublic(**await asyncio.to_thread(plan))


def angle_public(row: TrajectoryRow, angles: list[SampledAngle]) -> s.TrajectoryPublic:
    """A stored joint-angle trajectory: its angles per joint (each sample, and the hold to its end)."""
    return s.TrajectoryPublic(
        id=row.id, created_s=row.created_s, name=row.name, kind=row.kind, duration_s=row.duration_s,
        spec=row.spec, preview=s.Preview(t_s=[], T_C=[]), warnings=[],
        joints=[s.AnglePreview(joint=a.joint, t_s=[*a.t_s.tolist(), a.duration_s],
                               angle_deg=[*a.angle_deg.tolist(), float(a.angle_deg[-1])]) for a in angles],
    )  # fmt: skip


@router.get("/api/trajectories", response_model=s.TrajectoriesPublic)
def list_trajectories(inst: InstrumentDep) -> s.TrajectoriesPublic:
    """The stored trajectories, summarised (each one's spec and preview: GET /api/trajectories/{id})."""
    data = [trajectory_summary(r) for r in inst.index.trajectories()]
    return s.TrajectoriesPublic(data=data, count=len(data))


@router.get("/api/trajectories/{tid}", response_model=s.TrajectoryPublic)
def get_trajectory(inst: InstrumentDep, tid: int = TrajId) -> s.TrajectoryPublic:
    row = trajectory_row(inst, tid)
    if is_angle_spec(row.spec):
        return angle_public(row, inst.joints.angles(row))
    return trajectory_public(row, inst.sampled(row))


@router.delete("/api/trajectories/{tid}", status_code=204, dependencies=[Depends(may_change)])
def delete_trajectory(inst: InstrumentDep, tid: int = TrajId) -> Response:
    if not inst.index.delete_trajectory(tid):
        raise NotFound(f"no trajectory {tid}")
    return Response(status_code=204)
