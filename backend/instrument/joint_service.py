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
from smalab.backend.storage.index import RunRow, TrajectoryRow

if TYPE_CHECKING:
    from smalab.backend.instrument.core import Instrument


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
