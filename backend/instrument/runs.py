"""The run queue: create runs, start the next when the rig is free, stop, wait. (What a
killed server left unfinished is marked at start-up by `run_recovery`.)"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from smalab.backend import __version__
from smalab.backend.control.controllers import PlantKnowledge
from smalab.backend.control.heating_plan import HeatingPlan
from smalab.backend.control.model import ModelGains
from smalab.backend.control.paper import PaperGains
from smalab.backend.control.program import PLANNED, ProgramOptions
from smalab.backend.errors import Conflict, Invalid, NotFound
from smalab.backend.instrument import heating_plans as hp
from smalab.backend.instrument import programs as pg
from smalab.backend.instrument.joint_runs import references as joint_references
from smalab.backend.instrument.listeners import PlanningNote
from smalab.backend.instrument.programs import WireProgram
from smalab.backend.loop import messages as m
from smalab.backend.loop.joint_guard import PairGuard
from smalab.backend.storage.index import Index
from smalab.backend.storage.index_rows import FINAL_STATES, RunRow, TrajectoryRow
from smalab.backend.trajectories import RigLimits, Sampled, TrajectoryError, parse_json, sample

log = logging.getLogger("smalab")


@dataclass(frozen=True)
class Claimed:
    """A run sent to the loop, waiting for its run_started: what its file will carry."""

    run_id: int
    path: Path
    attrs: dict[str, Any]
    duration_s: float


@dataclass(frozen=True)
class Planning:
    """A run at the head of the queue whose heating plans are being made (heating_plans.py)."""

    run_id: int
    stored: list[dict[str, Any]]
    refs: list[Sampled | None]
    plant: PlantKnowledge
    version: int | None
    wires: list[int]  # the wires planned, in the order of the planner's jobs
    preheat: bool


class RunQueue:
    def __init__(
        self,
        index: Index,
        storage: Path,
        n_wires: int,
        limits: RigLimits,
        max_width_ms: float,
        default_seed: int,
        sampled: Callable[[TrajectoryRow], Sampled],
        send: Callable[[m.Command], None],
        file_attrs: Callable[[], dict[str, Any]],
        plant: Callable[[], tuple[PlantKnowledge, int | None]],
        planner: hp.Planner | None = None,
        notify: Callable[[PlanningNote], None] = lambda _: None,
    ) -> None:
        self.index = index
        self.storage = storage
        self.n_wires = n_wires
        self.limits = limits
        self.max_width_ms = max_width_ms
        self.default_seed = default_seed
        self._sampled = sampled
        self._send = send
        self._file_attrs = file_attrs
        self._plant = plant
        self.claimed: Claimed | None = None  # sent to the loop, not yet started or refused
        self.planner = planner
        self._notify = notify  # the listeners (the WebSocket): a run's planning phase
        self.planning: Planning | None = None  # its plans being made, then sent to the loop
        # A queued run as it starts (JointService.replan_at_start: a joint run re-planned from the
        # rig's state then); Invalid: it cannot run.
        self.replan: Callable[[RunRow], RunRow] = lambda run: run

    def path_for(self, rid: int) -> Path:
        return self.storage / "runs" / f"run-{rid:06d}.h5"

    def create(
        self,
        programs: Sequence[WireProgram],
        paper: PaperGains,
        model: ModelGains,
        seed: int | None,
        preheat: bool,
        purpose: str = "run",
        job: dict[str, Any] | None = None,
        metadata: dict[str, Any] | None = None,
    ) -> int:
        """Check and queue a run (raises NotFound / Invalid, changing nothing); its metadata
        (checked) is in the index with it, so no reader ever sees the run without it."""
        stored, refs = pg.resolve(programs, self.n_wires, self.index.trajectory, self._sampled, self.limits)
        hp.check(pg.controllers(stored), refs)  # a plan that cannot be made: 422, nothing queued
        first = next(p for p in stored if p["trajectory"] is not None)
        duration = max(r.duration_s for r in refs if r is not None)
        gains = {"paper": asdict(paper), "model": asdict(model)}
        return self.index.add_run(
            first["trajectory_id"] or 0, first["controller"], seed, preheat, duration, gains,
            self.path_for, purpose, job, wires=stored, metadata=metadata,
        )  # fmt: skip

    def create_joint(
        self,
        stored: list[dict[str, Any]],
        paper: PaperGains,
        model: ModelGains,
        seed: int | None,
        job: dict[str, Any],
        metadata: dict[str, Any] | None = None,
    ) -> int:
        """Queue a joint run: its planned programs (backend/instrument/joint_runs.py), checked."""
        first = next(p for p in stored if p["kind"] != "off")
        duration = max(p["duration_s"] for p in stored)
        gains = {"paper": asdict(paper), "model": asdict(model)}
        return self.index.add_run(
            0, first["controller"], seed, False, duration, gains, self.path_for, "run", job,
            wires=stored, metadata=metadata,
        )  # fmt: skip

    def start_next(self, busy: bool) -> None:
        """Start the oldest queued run unless the rig is busy, tripped or has a run claimed or
        planning; a run with `planned` wires is planned first (plan_done sends it)."""
        if busy or self.claimed is not None or self.planning is not None:
            return
        queued = self.queued()
        if not queued:
            return
        run = queued[0]
        try:
            run = self.replan(run)  # a joint run: planned for the state it starts in
            stored, refs = self._references(run)
        except (Invalid, NotFound, TrajectoryError) as exc:
            self.index.update_run(run.id, state="stopped", reason=f"it cannot run: {exc}")
            return self.start_next(busy)
        plant, version = self._plant()
        names = pg.controllers(stored)
        planned = hp.planned_wires(names, refs)
        if planned and self.planner is not None:
            try:
                hp.check(names, refs)
            except Invalid as exc:
                self.index.update_run(run.id, state="stopped", reason=f"it cannot run: {exc}")
                return self.start_next(busy)
            self._plan(run, stored, refs, plant, version, planned)
            return
        self._send_start(run, stored, refs, plant, version, ())

    def _plan(
        self, run: RunRow, stored: list[dict[str, Any]], refs: list[Sampled | None], plant: PlantKnowledge,
        version: int | None, planned: list[int],
    ) -> None:  # fmt: skip
        """Make the run's plans (one per distinct trajectory) in the planner; the run is `planning`."""
        keys: dict[str, int] = {}
        jobs: list[tuple[Sampled, PlantKnowledge, bool, float | None]] = []
        order: list[int] = []
        for w in planned:
            key = json.dumps(stored[w]["trajectory"], sort_keys=True)
            if key not in keys:
                keys[key] = len(jobs)
                ref = refs[w]
                assert ref is not None
                jobs.append((ref, plant, run.preheat, self.max_width_ms))
            order.append(keys[key])
        assert self.planner is not None
        self.planning = Planning(run.id, stored, refs, plant, version, order, run.preheat)
        job = self.planner.start(run.id, jobs)
        phase = {"phase": "planning", "started_s": job.started_s, "estimate_s": round(job.estimate_s, 1)}
        self.index.update_run(
            run.id, state="planning", calibration_version=version, job={**(run.job or {}), "plan": phase}
        )
        self._notify(PlanningNote(run.id, "planning", job.started_s, estimate_s=round(job.estimate_s, 1)))

    def plan_done(
        self, run_id: int, plans: list[HeatingPlan | None] | None, error: str | None, secs: float
    ) -> bool:
        """The planner's result for the planning run: send it to the loop (True), or end it
        stopped with the reason (False: the caller starts the next)."""
        p = self.planning
        if p is None or p.run_id != run_id:
            return False  # stopped or cancelled meanwhile
        self.planning = None
        run = self.index.run(run_id)
        if run is None or run.state != "planning":
            return False
        if plans is None:
            why = f"its heating plan could not be made: {error}"
            self.index.update_run(run_id, state="stopped", reason=why, ended_s=time.time())
            self._notify(PlanningNote(run_id, "stopped", time.time(), reason=why))
            return False
        per_wire: list[HeatingPlan | None] = [None] * len(p.refs)
        record: list[dict[str, Any] | None] = [None] * len(p.refs)
        for w, k in zip(hp.planned_wires(pg.controllers(p.stored), p.refs), p.wires, strict=True):
            per_wire[w] = plans[k]
            record[w] = hp.provenance(
                plans[k], p.plant, p.version, round(secs, 2), p.preheat, self.max_width_ms
            )
        made = {"phase": "made", "planning_s": round(secs, 2), "wires": record}
        self.index.update_run(run_id, job={**(run.job or {}), "plan": made})
        run = self.index.run(run_id)
        assert run is not None
        self._send_start(run, p.stored, p.refs, p.plant, p.version, tuple(per_wire))
        return True

    def _send_start(
        self, run: RunRow, stored: list[dict[str, Any]], refs: list[Sampled | None], plant: PlantKnowledge,
        version: int | None, plans: tuple[HeatingPlan | None, ...],
    ) -> None:  # fmt: skip
        """Claim the run and send it to the loop (its file is made at the loop's run_started)."""
        options = ProgramOptions(preheat=run.preheat, max_width_ms=self.max_width_ms)
        seed = run.seed if run.seed is not None else self.default_seed
        self.index.update_run(run.id, state="running", started_s=time.time(), calibration_version=version)
        first = next((p for p in stored if p["trajectory"] is not None), stored[0])
        attrs = {
            **self._file_attrs(),
            "run_id": run.id,
            "version": __version__,
            "controller": run.controller,
            "seed": seed,
            "preheat": int(run.preheat),
            "created": time.time(),
            "trajectory": first["trajectory"],  # the first programmed wire's (older readers)
            "programs": stored,
            "gains": run.gains,
            "purpose": run.purpose,
            "calibration_version": version if version is not None else 0,
            "plant": asdict(plant),
        }
        joint = (run.job or {}).get("joint_run")
        if joint is not None:
            attrs["joint_run"] = joint
        plan = (run.job or {}).get("plan")
        if plan is not None:
            attrs["plan"] = plan  # the planned wires' plans: what they were made from, what they predict
        self.claimed = Claimed(run.id, self.path_for(run.id), attrs, run.duration_s)
        self._send(
            m.StartRun(
                run.id,
                tuple(refs),
                options,
                PaperGains(**run.gains["paper"]),
                ModelGains(**run.gains["model"]),
                seed,
                plant=plant,
                controllers=pg.controllers(stored),
                wire_gains=pg.wire_gains(stored),
                pairs=tuple(
                    PairGuard((a, b), (t[0], t[1]))
                    for (a, b), t in zip(joint["pairs"], joint["thresholds_C"], strict=True)
                )
                if joint is not None
                else (),
                plans=plans,
            )
        )

    def _references(self, run: RunRow) -> tuple[list[dict[str, Any]], list[Sampled | None]]:
        """A queued run's programs and references: its own copies, sampled once for this run."""
        stored = pg.stored_programs(run, self.n_wires)
        refs: list[Sampled | None] = []
        for p in stored:
            if p.get("kind") == PLANNED:  # a joint run's own planned program
                refs.extend(joint_references([p]))
            elif p["trajectory"] is not None:
                refs.append(sample(parse_json(p["trajectory"]), self.limits))
            elif p["trajectory_id"] is not None:  # a run queued before per-wire programs
                row = self.index.trajectory(p["trajectory_id"])
                if row is None:
                    raise NotFound(f"its trajectory {p['trajectory_id']} was deleted")
                p["trajectory"] = row.spec
                refs.append(self._sampled(row))
            else:
                refs.append(None)
        return stored, refs

    def started(self, run_id: int) -> Claimed | None:
        """The loop started this run: its claim, handed to the recorder."""
        claim, self.claimed = self.claimed, None
        if claim is None or claim.run_id != run_id:
            log.error("run %s started, but run %s was claimed", run_id, claim.run_id if claim else None)
            return None
        return claim

    def refused(self, run_id: int, reason: str) -> None:
        self.index.update_run(run_id, state="stopped", reason=reason)
        if self.claimed is not None and self.claimed.run_id == run_id:
            self.claimed = None

    def cancel_queued(self, why: str) -> None:
        """A trip cancels the queue (and a plan being made): nothing starts by itself after one."""
        if self.planning is not None:
            self._cancel_planning(f"cancelled while its heating plan was being made: {why}")
        for run in self.index.runs():
            if run.state == "queued":
                self.index.update_run(run.id, state="stopped", reason=f"cancelled: {why}")

    def _cancel_planning(self, reason: str) -> None:
        p, self.planning = self.planning, None
        if p is None:
            return
        if self.planner is not None:
            self.planner.cancel(p.run_id)
        self.index.update_run(p.run_id, state="stopped", reason=reason, ended_s=time.time())
        self._notify(PlanningNote(p.run_id, "stopped", time.time(), reason=reason))

    def queued(self) -> list[RunRow]:
        """The queued runs, in the order they will start (the oldest first: start_next's order)."""
        return [r for r in self.index.runs() if r.state == "queued"]

    def remove(self, rid: int) -> RunRow:
        """Take a queued run out of the queue (it ends stopped, never having run); NotFound for
        no such run, Conflict for one that is not queued, changing nothing."""
        run = self.index.run(rid)
        if run is None:
            raise NotFound(f"no run {rid}")
        if run.state != "queued":
            raise Conflict(f"run {rid} is not queued: it is {run.state}")
        self.index.update_run(rid, state="stopped", reason="removed from the queue", ended_s=time.time())
        out = self.index.run(rid)
        assert out is not None
        return out

    def stop(self, rid: int) -> RunRow:
        run = self.index.run(rid)
        if run is None:
            raise NotFound(f"no run {rid}")
        if run.state == "queued":
            self.index.update_run(
                rid, state="stopped", reason="stopped before it started", ended_s=time.time()
            )
        elif run.state == "planning":
            why = "stopped while its heating plan was being made"
            if self.planning is not None and self.planning.run_id == rid:
                self._cancel_planning(why)
            else:  # its plan already given up (the planner's result on its way)
                self.index.update_run(rid, state="stopped", reason=why, ended_s=time.time())
        elif run.state == "running":
            self._send(m.StopRun(rid))
        else:
            raise Conflict(f"run {rid} is already {run.state}")
        out = self.index.run(rid)
        assert out is not None
        return out

    def wait(self, rid: int, timeout_s: float) -> RunRow:
        """Block until the run is in a final state (for scripts and tests)."""
        end = time.monotonic() + timeout_s
        while True:
            run = self.index.run(rid)
            if run is None:
                raise NotFound(f"no run {rid}")
            if run.state in FINAL_STATES or time.monotonic() > end:
                return run
            time.sleep(0.05)
