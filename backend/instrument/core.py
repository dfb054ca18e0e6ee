"""The instrument: the backend's side of the loop process, wiring the parts.

The loop link runs and supervises the loop process (a loop that dies is
restarted latched off). The pump (`pump`), about 50 times a second, takes the
loop's events and the new telemetry rows, dispatches each event (`dispatch`:
typed, with `match`), records the rows into the active run's file (recorder),
and only then hands both to the listeners and moves the ring position on: a
handler or listener that raises is logged and drops nothing. The run queue creates,
starts, stops and recovers runs (each a set of per-wire programs); the gains
book keeps requested and applied gains apart; the calibration service owns
the rig's calibration versions and fits.
"""

from __future__ import annotations

import logging
import math
import os
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smalab.backend.control.controllers import ControllerName, PlantKnowledge
from smalab.backend.control.model import ModelGains
from smalab.backend.control.paper import PaperGains
from smalab.backend.control.schedule import period_ticks
from smalab.backend.errors import Conflict
from smalab.backend.instrument import run_recovery
from smalab.backend.instrument.calibration import CalibrationService
from smalab.backend.instrument.dispatch import EventDispatch
from smalab.backend.instrument.gains import GainRequest, GainsBook
from smalab.backend.instrument.health import LoopView, health_report
from smalab.backend.instrument.heating_plans import Planner
from smalab.backend.instrument.joint_runs import check_pairs
from smalab.backend.instrument.joint_service import JointService
from smalab.backend.instrument.link import LoopLink
from smalab.backend.instrument.listeners import Listener, NoteAdded
from smalab.backend.instrument.notes import Notes
from smalab.backend.instrument.programs import WireProgram, check_wire_change, shorthand
from smalab.backend.instrument.pump import PUMP_S, Pump, row_dict
from smalab.backend.instrument.recorder import Recorder
from smalab.backend.instrument.runs import RunQueue
from smalab.backend.instrument.tables import RunTables
from smalab.backend.loop import messages as m
from smalab.backend.loop.config import LoopConfig
from smalab.backend.loop.safety import SafetyLimits
from smalab.backend.rigfile import RigSpec
from smalab.backend.rigfile_joints import all_wires_in_joints
from smalab.backend.runtable import RunTable
from smalab.backend.settings import Settings
from smalab.backend.storage.index import Index
from smalab.backend.storage.index_rows import RunRow, TrajectoryRow
from smalab.backend.trajectories import RigLimits, Sampled, Trajectory, parse_json, sample

log = logging.getLogger("smalab")


class Instrument:
    def __init__(self, settings: Settings, spec: RigSpec | None = None) -> None:
        if spec is None:
            spec, settings = settings.rig_spec()
        self.settings, self.spec, self.rig, self.model_wire = settings, spec, spec.rig, spec.model_wire
        self.storage = Path(settings.storage_dir)
        (self.storage / "runs").mkdir(parents=True, exist_ok=True)
        self.index = Index(self.storage / "index.sqlite")
        self.limits = RigLimits.for_rig(
            self.rig,
            self.model_wire,
            settings.max_temperature_C,
            settings.period_ms,
            antagonist=all_wires_in_joints(spec.file),
        )
        self.per = period_ticks(settings.period_ms, self.rig.tick_s)
        self.view = LoopView()
        self._lock = threading.RLock()
        self._sampled: dict[int, Sampled] = {}
        self.link = LoopLink(self.rig.n_wires, n_joints=len(self.rig.joints))
        self.joints = JointService(self)  # the rig's [[joint]] pairs: plans and joint runs
        self.gains = GainsBook(self.send)
        self.tables = RunTables(self.rig, self.model_wire, self.limits, self.per)
        self.calibration = CalibrationService(
            spec, settings, self.index, self.tables, self.storage, self.max_width_ms
        )
        self.recorder = Recorder(
            self.index, self.storage, self.rig.n_wires, self.rig.tick_s, settings.storage_min_free_mb,
            self.tables.metrics, lambda reason: self.send(m.Trip(reason)), self.calibration.run_finished,
            lambda p: self.tables.derived_columns(p, self.sensing_wire, self.sensing_param_sd),
            n_joints=len(self.rig.joints),
        )  # fmt: skip
        self.planner = Planner(self._plan_done)  # the `planned` controller's plans, off the loop
        self.queue = RunQueue(
            self.index, self.storage, self.rig.n_wires, self.limits, self.max_width_ms, settings.sim_seed,
            self.sampled, self.send, self._file_attrs, self._plant, self.planner,
            lambda note: self.pump.notify(note),
        )  # fmt: skip
        self.queue.replan = self.joints.replan_at_start
        self.notes = Notes(self.recorder, self.index, self._lock, self.rig.tick_s, self._note_added)
        self._ready = threading.Event()
        dispatch = EventDispatch(
            self.view, self.recorder, self.queue, self.gains, self._ready, self._start_next
        )
        self.pump = Pump(self.link, self._lock, dispatch, self._tend)

    # -- the parts' state, as the API reads it ------------------------------------
    @property
    def max_width_ms(self) -> float:
        """The widest pulse the controllers may ask for: a tick under the duty limit (ms)."""
        return (math.floor(self.settings.duty_limit * self.per) - 1) * self.rig.tick_s * 1000.0

    paper_gains = property(lambda self: self.gains.requested[0], doc="the paper gains requested")
    model_gains = property(lambda self: self.gains.requested[1], doc="the model gains requested")
    calibrations = property(lambda self: self.calibration.calibrations)
    calibration_version = property(lambda self: self.calibration.calibration_version)
    plant = property(lambda self: self.calibration.plant)
    sensing_wire = property(lambda self: self.calibration.sensing_wire)
    sensing_param_sd = property(lambda self: self.calibration.sensing_param_sd)

    @property
    def driver_error(self) -> str | None:
        """Why the rig's driver would not open, if it would not."""
        return self.view.driver_error

    def _plant(self) -> tuple[PlantKnowledge, int | None]:
        return self.calibration.plant, self.calibration.calibration_version

    @property
    def run_id(self) -> int | None:
        """The run the loop is running (or has been sent, or whose heating plan is being made)."""
        if self.recorder.rec is not None:
            return self.recorder.rec.run_id
        if self.queue.planning is not None:
            return self.queue.planning.run_id
        return self.queue.claimed.run_id if self.queue.claimed is not None else None

    # -- life ----------------------------------------------------------------------
    def loop_config(self, start_tripped: str | None = None) -> LoopConfig:
        s = self.settings
        return LoopConfig(
            rig=self.rig, driver=self.spec.driver, serial=self.spec.serial, s626=self.spec.s626,
            channels=self.spec.channels, driver_options=self.spec.options,
            sim_speed=s.sim_speed, period_ms=s.period_ms,
            limits=SafetyLimits(max_temperature_C=s.max_temperature_C, duty_limit=s.duty_limit),
            seed=s.sim_seed, watchdog_ms=s.watchdog_ms, realtime=s.realtime,
            allow_test_commands=s.allow_test_commands, parent_pid=os.getpid(), start_tripped=start_tripped,
        )  # fmt: skip

    def start(self) -> None:
        self.calibration.recover(run_recovery.recover(self.index, self.tables.metrics))
        self.link.spawn(self.loop_config(None))
        self.pump.start()
        if not self._ready.wait(60.0):
            raise RuntimeError("the loop process did not start within 60 s")
        if self.driver_error is not None:
            raise RuntimeError(f"the rig's driver could not start: {self.driver_error}")

    def close(self) -> None:
        self.planner.cancel()  # its run stays `planning` in the index: recovered at the next start
        self.link.stop()
        time.sleep(PUMP_S * 3)
        self.pump.stop(5.0)
        with self._lock:
            if self.recorder.rec is not None:
                self.recorder.finish("incomplete", "the server stopped during the run")
        self.recorder.close()
        self.link.close()
        self.index.close()

    def _note_added(self, note: NoteAdded) -> None:
        self.pump.notify(note)

    def send(self, cmd: m.Command) -> None:
        self.link.send(cmd)

    def subscribe(self, listener: Listener) -> Callable[[], None]:
        """Every telemetry batch and loop event, from the pump thread; returns the unsubscribe."""
        return self.pump.subscribe(listener)

    # -- trajectories ----------------------------------------------------------------
    def check_trajectory(self, spec: dict[str, Any]) -> tuple[Trajectory, Sampled]:
        """Parse, validate and sample (raises TrajectoryError)."""
        traj = parse_json(spec)
        return traj, sample(traj, self.limits)

    def add_trajectory(self, spec: dict[str, Any]) -> tuple[TrajectoryRow, Sampled]:
        traj, sampled = self.check_trajectory(spec)
        tid = self.index.add_trajectory(
            traj.name, traj.kind, sampled.duration_s, traj.model_dump(exclude_none=True)
        )
        row = self.index.trajectory(tid)
        assert row is not None
        self._sampled[tid] = sampled
        return row, sampled

    def sampled(self, row: TrajectoryRow) -> Sampled:
        """The trajectory's sampled form: sampled once (when added, or first asked for), then kept."""
        got = self._sampled.get(row.id)
        if got is None:
            got = self._sampled[row.id] = sample(parse_json(row.spec), self.limits)
        return got

    # -- runs ---------------------------------------------------------------------------
    def create_run(
        self,
        trajectory_id: int | None,
        controller: ControllerName = "paper",
        paper: PaperGains | None = None,
        model: ModelGains | None = None,
        seed: int | None = None,
        preheat: bool = False,
        *,
        wires: Sequence[WireProgram] | None = None,
        purpose: str = "run",
        job: dict[str, Any] | None = None,
        metadata: dict[str, Any] | None = None,
    ) -> RunRow:
        """Queue a run (started at once if the rig is free): one program per wire
        (`wires`; wires not named are held off), or the shorthand: `trajectory_id`
        with `controller` on every wire."""
        if wires is None:
            if trajectory_id is None:
                raise Conflict("a run needs a trajectory or per-wire programs")
            wires = shorthand(trajectory_id, controller, self.rig.n_wires)
        check_pairs(
            [p.wire for p in wires if p.trajectory_id is not None or p.plan is not None], self.joints.cannula
        )
        with self._lock:
            if self.view.tripped is not None:
                raise Conflict(f"the rig is tripped ({self.view.tripped}); reset first")
            problem = self.recorder.space_problem()
            if problem is not None:
                raise Conflict(f"{problem}: free some space first")
            rid = self.queue.create(
                wires, paper or self.paper_gains, model or self.model_gains, seed, preheat, purpose, job,
                metadata=metadata,
            )  # fmt: skip
            self._start_next()
        run = self.index.run(rid)
        assert run is not None
        return run

    def _start_next(self) -> None:
        with self._lock:
            self.queue.start_next(busy=self.recorder.rec is not None or self.view.tripped is not None)

    def stop_run(self, rid: int) -> RunRow:
        with self._lock:  # not while a plan's result is being sent
            out = self.queue.stop(rid)
            self._start_next()  # a run stopped while planning: the next one's turn
        return out

    def _plan_done(self, rid: int, plans: list[Any] | None, error: str | None, secs: float) -> None:
        """The planner's thread: the run's plans made (sent to the loop) or failed (the next run's turn)."""
        with self._lock:
            if self.view.tripped is not None:
                self.queue.cancel_queued(f"the rig tripped ({self.view.tripped})")
                return
            if not self.queue.plan_done(rid, plans, error, secs):
                self._start_next()

    def queued_runs(self) -> tuple[list[RunRow], int | None]:
        """(the queued runs in start order, the run they wait behind): one consistent view, not
        one taken while start_next moves a run from the one to the other."""
        with self._lock:
            return self.queue.queued(), self.run_id

    def remove_queued(self, rid: int) -> RunRow:
        with self._lock:  # not while start_next is taking it off the queue
            return self.queue.remove(rid)

    def wait_run(self, rid: int, timeout_s: float) -> RunRow:
        return self.queue.wait(rid, timeout_s)

    def run_table(self, run: RunRow) -> RunTable:
        return self.tables.run_table(run)

    def _file_attrs(self) -> dict[str, Any]:
        return {
            "config": {
                "settings": self.settings.model_dump(mode="json", exclude={"auth_token"}),
                "rig": asdict(self.rig),
                "model_wire": asdict(self.model_wire),
                "period_ms": self.settings.period_ms,
            }
        }

    # -- gains, safety, calibration -------------------------------------------------------
    def update_gains(
        self, paper: dict[str, float] | None = None, model: dict[str, float] | None = None,
        *, wire: int | None = None,
    ) -> GainRequest:  # fmt: skip
        """A partial change, merged into the requested gains under the book's lock; with
        `wire`, only that wire's program in the running run (Invalid / Conflict otherwise)."""
        if wire is not None:
            with self._lock:  # not between the pump's taking the run's claim and opening its file
                rid = self.run_id
            check_wire_change(self.index.run(rid) if rid is not None else None, wire, self.rig.n_wires)
        return self.gains.update(paper, model, wire)

    def estop(self, source: str) -> None:
        self.send(m.EStop(source))

    def reset(self) -> None:
        self.send(m.Reset())

    def activate_calibration(self, version: int | None) -> dict[str, Any] | None:
        return self.calibration.activate_calibration(version)

    def calibrate_constitutive(self, rid: int) -> dict[str, Any]:
        return self.calibration.calibrate_constitutive(rid)

    def start_thermal_calibration(
        self, widths_ms: list[float] | None, idle_s: float, hold_s: float, cool_s: float
    ) -> RunRow:
        def create(
            progs: list[WireProgram], p: PaperGains, mo: ModelGains, purpose: str, job: dict[str, Any]
        ) -> RunRow:
            return self.create_run(None, "paper", p, mo, None, False, wires=progs, purpose=purpose, job=job)

        latest = self.view.last_row or {}
        return self.calibration.start_thermal(
            widths_ms, idle_s, hold_s, cool_s, latest, self.view.tripped, create
        )

    # -- the pump's round, under the lock ---------------------------------------------------
    def pump_once(self) -> None:
        self.pump.once()

    def _tend(self, rows: NDArray[np.void]) -> None:
        """The rows recorded into the running run's file; the queue and the loop process tended."""
        if len(rows):
            self.view.last_row = row_dict(rows[-1])
        self.recorder.append(rows)
        if self.recorder.tend():
            self._start_next()
        self._supervise()

    def _supervise(self) -> None:
        """A dead loop process: the run ends tripped, a new loop starts latched off."""
        code = self.link.died()
        if code is None:
            return
        reason = f"the control loop process died (exit code {code}); restarted with outputs off"
        log.error(reason)
        if self.recorder.rec is not None:
            self.recorder.finish("tripped", reason)
        if self.queue.claimed is not None:
            self.queue.refused(self.queue.claimed.run_id, reason)
        self.view.tripped = reason
        self.view.restarts += 1
        self.view.ready = False
        self.link.spawn(self.loop_config(reason))
        self.gains.forget_pending()

    def health(self) -> dict[str, Any]:
        with self._lock:
            link = self.link
            return health_report(
                self.view, self.settings, self.spec, alive=link.alive, pid=link.pid, run_id=self.run_id
            )
