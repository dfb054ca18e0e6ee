"""The `*Public` models of `schemas.py` built from the instrument's own records.

Each function takes what it presents (a row, a record, the instrument) and
returns the response model; the routers only choose which.
"""

from __future__ import annotations

import time
from dataclasses import asdict, replace

import numpy as np

from smalab.backend.api import schemas as s
from smalab.backend.api.schemas.health import CalibrationHealth, StorageHealth
from smalab.backend.api.state import Lab
from smalab.backend.control.model import ModelGains
from smalab.backend.control.paper import PaperGains
from smalab.backend.errors import NotFound
from smalab.backend.instrument import Instrument
from smalab.backend.instrument.programs import stored_programs
from smalab.backend.storage.index_rows import RunRow, TrajectoryRow
from smalab.backend.storage.provenance import iso_time
from smalab.backend.storage.space import MB, free_bytes
from smalab.backend.trajectories import QUASI_STATIC_HEATING_RATE, QUASI_STATIC_STRAIN_RATE, Sampled

PREVIEW_POINTS = 2000


# -- health and rig ----------------------------------------------------------------
def health_public(lab: Lab, lease_token: str | None = None) -> s.HealthPublic:
    """`lease_token`: the asker's X-Lease header (the lease says whether it is theirs)."""
    h = lab.instrument.health()
    lease = lab.access.lease()
    h["lease"] = None
    h["viser_url"] = lab.view.url
    h["storage"] = storage_health(lab.instrument, lab.settings.storage_min_free_mb)
    h["calibration"] = CalibrationHealth(
        version=lab.instrument.calibration_version, problem=lab.instrument.calibrations.problem
    )
    if lease is not None:
        h["lease"] = {
            "holder": lease.holder,
            "expires_in_s": max(lease.expires - time.monotonic(), 0.0),
            "yours": lab.access.holds(lease_token),
        }
    return s.HealthPublic(**h)


def storage_health(inst: Instrument, min_free_mb: float) -> StorageHealth:
    """Read-only while free space is below the margin (checked now: a disk full at start-up,
    or one that filled since, or freed)."""
    reason = inst.recorder.space_problem()
    try:
        free_mb: float | None = free_bytes(inst.storage) / MB
    except OSError:
        free_mb = None
    return StorageHealth(
        read_only=reason is not None, reason=reason, free_mb=free_mb, min_free_mb=min_free_mb
    )


def rig_public(inst: Instrument, period_ms: float) -> s.RigPublic:
    spec = inst.spec
    return s.RigPublic(
        name=spec.name,
        driver=spec.driver,
        source=spec.source,
        device=spec.device,
        dry_run=spec.serial is not None and not spec.serial.armed,
        wire_names=[w.name or f"wire {k}" for k, w in enumerate(spec.file.wires)],
        n_wires=inst.rig.n_wires,
        ambient_C=inst.limits.ambient_C,
        max_temperature_C=inst.limits.max_temperature_C,
        a2_per_s=inst.limits.a2_per_s,
        period_ms=period_ms,
        tick_s=inst.rig.tick_s,
        quasi_static_C_per_s=QUASI_STATIC_HEATING_RATE,
        quasi_static_strain_per_s=QUASI_STATIC_STRAIN_RATE,
        eps_L=inst.model_wire.eps_L,
        wire_length_mm=inst.model_wire.length_cm * 10,
        wire_diameter_mm=inst.model_wire.d_cm * 10,
        arc_radius_mm=inst.model_wire.r0_cm * 10,
        joints=_rig_joints(inst),
    )


def _rig_joints(inst: Instrument) -> list[s.RigJoint]:
    c = inst.joints.cannula
    if c is None:
        return []
    k_ = c.cannula
    return [
        s.RigJoint(joint=k, name=c.names[k], wires=list(c.pairs[k]), segment_mm=k_.segments_mm[k],
                   bend_mm=k_.bend_mm[k], range_deg=list(k_.ranges_deg[k]), sensor=c.sensors[k].kind)
        for k in range(len(c.names))
    ]  # fmt: skip


# -- trajectories ------------------------------------------------------------------
def trajectory_public(row: TrajectoryRow, sampled: Sampled) -> s.TrajectoryPublic:
    """A stored trajectory with its preview: at most PREVIEW_POINTS samples, plus the hold to its end."""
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


def trajectory_summary(row: TrajectoryRow) -> s.TrajectorySummary:
    return s.TrajectorySummary(
        id=row.id, created_s=row.created_s, name=row.name, kind=row.kind, duration_s=row.duration_s
    )


# -- runs ------------------------------------------------------------------------------
def run_public(run: RunRow, n_wires: int) -> s.RunPublic:
    fields = {k: v for k, v in asdict(run).items() if k not in ("path", "job", "wires")}
    fields["trajectory_id"] = run.trajectory_id or None  # 0: the run's own plan
    return s.RunPublic(
        **fields,
        wires=[s.WirePublic(**p) for p in stored_programs(run, n_wires)],
        start_time=iso_time(run.started_s) if run.started_s is not None else None,
        links=s.RunLinks(
            csv=f"/api/runs/{run.id}/data.csv",
            h5=f"/api/runs/{run.id}/data.h5",
            nc=f"/api/runs/{run.id}/data.nc",
        ),
        joint_run=(run.job or {}).get("joint_run"),
        plan=plan_public(run),
    )


def plan_public(run: RunRow) -> s.HeatingPlanPublic | None:
    plan = (run.job or {}).get("plan")
    if plan is None:
        return None
    out = s.HeatingPlanPublic(**plan)
    if out.phase == "planning" and run.state != "planning":
        out.phase = "given up"  # the run ended (stopped, tripped, the server killed) before its plan was made
    elif out.phase == "planning" and out.started_s is not None:
        out.elapsed_s = round(max(0.0, time.time() - out.started_s), 1)
    return out


# -- gains -----------------------------------------------------------------------------
def merged_gains(
    inst: Instrument,
    update: s.GainsUpdate | None,
    base: tuple[PaperGains, ModelGains] | None = None,
) -> tuple[PaperGains, ModelGains]:
    """The requested gains (or `base`) with an update's fields over them (a run's own gains;
    a live change is merged by the instrument, under its lock)."""
    paper, model = base or (inst.paper_gains, inst.model_gains)
    if update is not None:
        if update.paper is not None:
            paper = replace(paper, **update.paper.model_dump(exclude_none=True))
        if update.model is not None:
            model = replace(model, **update.model.model_dump(exclude_none=True))
    return paper, model


def gains_public(inst: Instrument) -> s.GainsPublic:
    paper, model = inst.gains.applied
    return s.GainsPublic(
        paper=s.PaperGainsPublic(**asdict(inst.paper_gains)),
        model=s.ModelGainsPublic(**asdict(inst.model_gains)),
        applied=s.AppliedGainsPublic(
            paper=s.PaperGainsPublic(**asdict(paper)), model=s.ModelGainsPublic(**asdict(model))
        ),
    )


# -- calibration ------------------------------------------------------------------------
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


def calibration_public(inst: Instrument, version: int | None) -> s.CalibrationPublic:
    record = inst.calibrations.get(version) if version is not None else None
    if version is not None and record is None:
        raise NotFound(f"no calibration version {version}")
    rec = record or {}
    figures = {n: f"/api/calibration/versions/{version}/{n}" for n in rec.get("figures", [])}
    return s.CalibrationPublic(
        version=version,
        active=version == inst.calibration_version,
        created_s=rec.get("created_s"),
        parent_version=rec.get("parent_version"),
        thermal=rec.get("thermal"),
        constitutive=rec.get("constitutive"),
        figures=figures,
    )
