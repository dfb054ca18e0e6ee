"""The instrument's joint runs: plan previews and joint runs on a rig with [[joint]] sections
(the parts: backend/instrument/joint_runs.py)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from smalab.backend.control.controllers import ControllerName
from smalab.backend.control.model import ModelGains
from smalab.backend.control.paper import PaperGains
from smalab.backend.errors import Conflict, Invalid, NotFound
from smalab.backend.instrument import joint_runs as jr
from smalab.backend.planning.angle_trajectory import SampledAngle, sample_angle
from smalab.backend.rigfile_joints import CannulaRig, cannula_of
from smalab.backend.storage.index_rows import RunRow, TrajectoryRow

if TYPE_CHECKING:
    from smalab.backend.instrument.core import Instrument


# The driver whose rig the loop makes afresh at each run's start (process.py: `reset_rig` with the
# run's seed, so runs on the sim are reproducible): every run starts cold at 0°, as planned.
FRESH_AT_EACH_RUN = "sim"


class JointService:
    def __init__(self, inst: Instrument) -> None:
        self.inst = inst
        self.cannula: CannulaRig | None = cannula_of(inst.spec.file)

    def preview(self, req: jr.JointRequest) -> dict[str, Any]:
        """The plan (raises PlanRefusal / Invalid; nothing is stored)."""
        plans = jr.plan(req, self.cannula)
        assert self.cannula is not None
        jr.check_exclusive(plans, self.cannula)
        return jr.summary(plans, self.cannula)

    def create_run(
        self,
        req: jr.JointRequest,
        controller: ControllerName,
        paper: PaperGains,
        model: ModelGains,
        seed: int | None,
        metadata: dict[str, Any] | None = None,
    ) -> RunRow:
        """Plan, check and queue a joint run (started at once if the rig is free); refused
        (PlanRefusal, Invalid, Conflict) before anything is stored or started."""
        inst = self.inst
        plans = jr.plan(req, self.cannula)
        c = self.cannula
        assert c is not None
        jr.check_exclusive(plans, c)
        stored = jr.stored_programs(plans, c, inst.rig.n_wires, controller)
        job = jr.job(req, plans, c)
        with inst._lock:
            if inst.view.tripped is not None:
                raise Conflict(f"the rig is tripped ({inst.view.tripped}); reset first")
            problem = inst.recorder.space_problem()
            if problem is not None:
                raise Conflict(f"{problem}: free some space first")
            rid = inst.queue.create_joint(stored, paper, model, seed, job, metadata)
            inst._start_next()
        run = inst.index.run(rid)
        assert run is not None
        return run

    def replan_at_start(self, run: RunRow) -> RunRow:
        """A queued joint run as it starts: re-planned from the state the rig is in then (each
        planned joint's wires' temperatures and its angle, the latest reading) when that is not
        the state it was planned for (a wire 2 °C warmer, the joint 0.5° away), its programs and
        plan replaced in the index (and so in its file), the state recorded either way
        (`joint_run.start`). Invalid in words when the plan no longer fits (the run then does
        not start). A run of single wires, no reading yet, or the simulated rig (made afresh at
        each run's start): as it is."""
        joint = (run.job or {}).get("joint_run")
        c = self.cannula
        if self.inst.spec.driver == FRESH_AT_EACH_RUN:
            return run  # its planned-for state: the loop resets the simulated rig at a run's start
        measured = jr.measured_starts(self.inst.view.last_row, joint, c)
        if joint is None or c is None or measured is None:
            return run
        req = jr.JointRequest(joint["trajectory"], joint["rule"], joint["early_C"], joint["stretch"])
        planned = [p["joint"] for p in joint["plan"]["joints"]]
        why = jr.start_differs(measured, joint, planned, c.plant.ambient_C)
        if why is None:
            start = jr.start_record(measured, planned, None)
            job = {**(run.job or {}), "joint_run": {**joint, "start": start}}
            self.inst.index.update_run(run.id, job=job)
        else:
            try:
                plans = jr.plan(req, c, measured)
                jr.check_exclusive(plans, c)
            except Invalid as exc:
                raise Invalid(f"from the state it starts in ({why}) the plan no longer fits: {exc}") from None
            stored = jr.stored_programs(plans, c, self.inst.rig.n_wires, run.controller)
            new = jr.job(req, plans, c)["joint_run"]
            job = {**(run.job or {}), "joint_run": {**new, "start": jr.start_record(measured, planned, why)}}
            duration = max(p["duration_s"] for p in stored)
            self.inst.index.update_run(run.id, job=job, wires=stored, duration_s=duration)
        out = self.inst.index.run(run.id)
        assert out is not None
        return out

    def joint_run(self, run_id: int) -> dict[str, Any] | None:
        """A run's joint record (its plan, pairs, thresholds), or None for a run of single wires."""
        run = self.inst.index.run(run_id)
        return None if run is None else (run.job or {}).get("joint_run")

    # -- joint-angle trajectories -----------------------------------------------------------
    def add_trajectory(self, spec: dict[str, Any], max_s: float) -> tuple[TrajectoryRow, list[SampledAngle]]:
        """Store a joint-angle trajectory (Invalid in words, storing nothing)."""
        angles = self.check_trajectory(spec, max_s)
        trajs = jr.parse(spec, self.cannula)
        name = next((t.name for t in trajs if t.name), None)
        kind = "angle_" + ("joints" if "joints" in spec else trajs[0].kind)
        tid = self.inst.index.add_trajectory(name, kind, max(a.duration_s for a in angles), spec)
        row = self.inst.index.trajectory(tid)
        assert row is not None
        return row, angles

    def check_trajectory(self, spec: dict[str, Any], max_s: float) -> list[SampledAngle]:
        angles = [sample_angle(t) for t in jr.parse(spec, self.cannula)]
        for a in angles:
            if not a.duration_s <= max_s:
                raise Invalid(
                    f"joint {a.joint}'s trajectory lasts {a.duration_s:g} s; the limit is {max_s:g} s"
                )
        return angles

    def angles(self, row: TrajectoryRow) -> list[SampledAngle]:
        return [sample_angle(t) for t in jr.parse(row.spec, self.cannula)]

    def request(
        self, spec: dict[str, Any] | None, trajectory_id: int | None, rule: jr.RuleName,
        early_C: float | None, stretch: bool, tip_path: jr.TipPathIn | None = None,
    ) -> jr.JointRequest:  # fmt: skip
        """The joint request from an inline trajectory, a stored one or a tip path (NotFound,
        Invalid; a tip waypoint out of reach: TipUnreachable)."""
        if tip_path is not None:
            spec = jr.tip_path_spec(tip_path.waypoints_mm, tip_path.t_s, tip_path.sample_s, self.cannula)
        elif spec is None:
            assert trajectory_id is not None
            row = self.inst.index.trajectory(trajectory_id)
            if row is None:
                raise NotFound(f"no trajectory {trajectory_id}")
            if not jr.is_angle_spec(row.spec):
                raise Invalid(
                    f"trajectory {trajectory_id} is a wire's {row.kind} trajectory, not a joint-angle one "
                    '("variable": "angle_deg"): run it with trajectory_id or wires'
                )
            spec = row.spec
        return jr.JointRequest(spec, rule, early_C, stretch)
