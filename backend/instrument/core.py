"""The instrument: the backend's side of the loop process, wiring the parts.

The loop link runs and supervises the loop process (a loop that dies is
restarted latched off). A pump thread, about 50 times a second, takes the
loop's events and the new telemetry rows, dispatches each event (typed, with
`match`), records the rows into the active run's file (recorder), and only
then hands both to the listeners and moves the ring position on: a handler
or listener that raises is logged and drops nothing. The run queue creates,
starts, stops and recovers runs (each a set of per-wire programs); the gains
book keeps requested and applied gains apart; the calibration service owns
the rig's calibration versions and fits.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, assert_never

import numpy as np

from smalab.backend import __version__
from smalab.backend.control.controllers import ControllerName, PlantKnowledge
from smalab.backend.control.model import ModelGains
from smalab.backend.control.paper import PaperGains
from smalab.backend.control.schedule import period_ticks
from smalab.backend.errors import Conflict
from smalab.backend.instrument.calibration import CalibrationService
from smalab.backend.instrument.gains import GainRequest, GainsBook
from smalab.backend.instrument.link import LoopLink
from smalab.backend.instrument.listeners import Listener, Notification, Telemetry
from smalab.backend.instrument.programs import WireProgram, shorthand
from smalab.backend.instrument.recorder import Recorder
from smalab.backend.instrument.runs import RunQueue
from smalab.backend.instrument.tables import RunTables
from smalab.backend.loop import messages as m
from smalab.backend.loop.process import LoopConfig
from smalab.backend.loop.safety import SafetyLimits
from smalab.backend.loop.timing import sim_clock_health
from smalab.backend.rigfile import RigSpec
from smalab.backend.runtable import RunTable
from smalab.backend.settings import Settings
from smalab.backend.storage.index import Index, RunRow, TrajectoryRow
from smalab.backend.trajectories import RigLimits, Sampled, Trajectory, parse_json, sample

log = logging.getLogger("smalab")

PUMP_S = 0.02  # the pump's period: telemetry batches about 50 times a second


@dataclass
class LoopView:
    """What the backend knows of the loop, from its events."""

    ready: bool = False
    tripped: str | None = None
    stats: dict[str, Any] = field(default_factory=dict)  # the latest Stats event's figures
    realtime: dict[str, bool] = field(default_factory=dict)
    restarts: int = 0
    last_row: dict[str, Any] = field(default_factory=dict)


class Instrument:
    def __init__(self, settings: Settings, spec: RigSpec | None = None) -> None:
        if spec is None:
            spec, settings = settings.rig_spec()
        self.settings, self.spec, self.rig, self.model_wire = settings, spec, spec.rig, spec.model_wire
        self.storage = Path(settings.storage_dir)
        (self.storage / "runs").mkdir(parents=True, exist_ok=True)
        self.index = Index(self.storage / "index.sqlite")
        self.limits = RigLimits.for_rig(
            self.rig, self.model_wire, settings.max_temperature_C, settings.period_ms
        )
        self.per = period_ticks(settings.period_ms, self.rig.tick_s)
        self.view = LoopView()
        self.driver_error: str | None = None  # why the driver would not open, if it would not
        self._lock = threading.RLock()
        self._listeners: list[Listener] = []
        self._sampled: dict[int, Sampled] = {}
        self.link = LoopLink(self.rig.n_wires)
        self.gains = GainsBook(self.send)
        self.tables = RunTables(self.rig, self.model_wire, self.limits, self.per)
        self.calibration = CalibrationService(
            spec, settings, self.index, self.tables, self.storage, self.max_width_ms
        )
        self.recorder = Recorder(
            self.index, self.storage, self.rig.n_wires, self.rig.tick_s, settings.storage_min_free_mb,
            self.tables.metrics, lambda reason: self.send(m.Trip(reason)), self.calibration.run_finished,
        )  # fmt: skip
        self.queue = RunQueue(
            self.index, self.storage, self.rig.n_wires, self.limits, self.max_width_ms, settings.sim_seed,
            self.sampled, self.send, self._file_attrs, self._plant,
        )  # fmt: skip
        self._stop = threading.Event()
        self._ready = threading.Event()
        self._pump: threading.Thread | None = None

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

    def _plant(self) -> tuple[PlantKnowledge, int | None]:
        return self.calibration.plant, self.calibration.calibration_version

    @property
    def run_id(self) -> int | None:
        """The run the loop is running (or has been sent)."""
        if self.recorder.rec is not None:
            return self.recorder.rec.run_id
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
        self.calibration.recover(self.queue.recover(self.tables.metrics))
        self.link.spawn(self.loop_config(None))
        self._pump = threading.Thread(target=self._pump_loop, name="smalab-pump", daemon=True)
        self._pump.start()
        if not self._ready.wait(60.0):
            raise RuntimeError("the loop process did not start within 60 s")
        if self.driver_error is not None:
            raise RuntimeError(f"the rig's driver could not start: {self.driver_error}")

    def close(self) -> None:
        self.link.stop()
        time.sleep(PUMP_S * 3)
        self._stop.set()
        if self._pump is not None:
            self._pump.join(5.0)
        with self._lock:
            if self.recorder.rec is not None:
                self.recorder.finish("incomplete", "the server stopped during the run")
        self.recorder.close()
        self.link.close()
        self.index.close()

    def send(self, cmd: m.Command) -> None:
        self.link.send(cmd)

    def subscribe(self, listener: Listener) -> Callable[[], None]:
        with self._lock:
            self._listeners.append(listener)

        def unsubscribe() -> None:
            with self._lock, contextlib.suppress(ValueError):
                self._listeners.remove(listener)

        return unsubscribe

    def _notify(self, note: Notification) -> None:
        for listener in list(self._listeners):
            try:
                listener(note)
            except Exception:  # a broken listener must not stop the pump nor the others
                log.exception("listener failed")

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
    ) -> RunRow:
        """Queue a run (started at once if the rig is free): one program per wire
        (`wires`; wires not named are held off), or the shorthand: `trajectory_id`
        with `controller` on every wire."""
        if wires is None:
            if trajectory_id is None:
                raise Conflict("a run needs a trajectory or per-wire programs")
            wires = shorthand(trajectory_id, controller, self.rig.n_wires)
        with self._lock:
            if self.view.tripped is not None:
                raise Conflict(f"the rig is tripped ({self.view.tripped}); reset first")
            problem = self.recorder.space_problem()
            if problem is not None:
                raise Conflict(f"{problem}: free some space first")
            rid = self.queue.create(
                wires, paper or self.paper_gains, model or self.model_gains, seed, preheat, purpose, job
            )
            self._start_next()
        run = self.index.run(rid)
        assert run is not None
        return run

    def _start_next(self) -> None:
        with self._lock:
            self.queue.start_next(busy=self.recorder.rec is not None or self.view.tripped is not None)

    def stop_run(self, rid: int) -> RunRow:
        return self.queue.stop(rid)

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
        self, paper: dict[str, float] | None = None, model: dict[str, float] | None = None
    ) -> GainRequest:
        """A partial change, merged into the requested gains under the book's lock."""
        return self.gains.update(paper, model)

    def set_gains(self, paper: PaperGains, model: ModelGains) -> None:
        self.gains.update(asdict(paper), asdict(model))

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

    # -- the pump ---------------------------------------------------------------------------
    def _pump_loop(self) -> None:
        while not self._stop.is_set():
            try:
                self.pump_once()
            except Exception:
                log.exception("telemetry pump failed; carrying on")
            time.sleep(PUMP_S)

    def pump_once(self) -> None:
        """Events dispatched, rows recorded, then both handed on; only then the ring position moves."""
        events = self.link.events()
        rows, position, lost = self.link.peek()
        if lost:
            log.warning("telemetry ring overran: %d rows lost", lost)
        with self._lock:
            for ev in events:
                try:
                    self._on_event(ev)
                except Exception:
                    log.exception("handling the loop's %s event failed", ev.kind)
            if len(rows):
                self.view.last_row = row_dict(rows[-1])
            self.recorder.append(rows)
            if self.recorder.tend():
                self._start_next()
            self._supervise()
        if len(rows):
            self._notify(Telemetry(rows))
        for ev in events:
            self._notify(ev)
        self.link.commit(position)

    def _on_event(self, ev: m.Event) -> None:
        rec = self.recorder
        match ev:
            case m.LoopReady():
                self.view.realtime = {"sched_fifo": ev.sched_fifo, "mlock": ev.mlock}
                if ev.tripped:
                    self.view.tripped = ev.tripped
            case m.DriverOpen():
                self.view.ready, self.driver_error = True, None
                self._ready.set()
            case m.DriverFailed():
                self.driver_error = ev.message
                log.error("the rig's driver could not start: %s", ev.message)
                self._ready.set()
            case m.Stats():
                self.view.stats = {
                    **ev.lateness,
                    "events_dropped": ev.events_dropped,
                    "gc_max_us": ev.gc_max_us,
                    "sim_speed_actual": ev.sim_speed_actual,
                    "sim_slowed_s": ev.sim_slowed_s,
                }
            case m.Tripped():
                self.view.tripped = ev.reason
                self.queue.cancel_queued(f"the rig tripped ({ev.reason})")
                rec.event(ev.run_id, ev.record(), always=True)
            case m.ResetDone():
                self.view.tripped = None
                rec.event(None, ev.record(), always=True)
                self._start_next()
            case m.RunStarted():
                claim = self.queue.started(ev.run_id)
                if claim is not None:
                    rec.start(claim.run_id, claim.path, claim.attrs, ev.tick, claim.duration_s)
                rec.event(ev.run_id, ev.record())
            case m.PreheatDone():
                rec.preheat_done(ev.run_id, ev.start_s)
                rec.event(ev.run_id, ev.record())
            case m.RunEnded():
                rec.event(ev.run_id, ev.record())
                rec.ended(ev.run_id, ev.tick, ev.state, ev.reason)
            case m.GainsApplied():
                rec.event(ev.run_id, ev.record())
                for change in self.gains.on_applied(ev):
                    rec.event(None, change, always=True)
            case m.Refused():
                if ev.run_id is not None:
                    self.queue.refused(ev.run_id, ev.reason)
                    rec.refused(ev.run_id)
                    self._start_next()
            case m.LoopError():
                log.error("the control loop failed:\n%s", ev.traceback)
            case _:
                assert_never(ev)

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

    # -- health ----------------------------------------------------------------------------
    def health(self) -> dict[str, Any]:
        with self._lock:
            stats = self.view.stats
            return {
                "status": "ok" if self.view.ready and self.link.alive else "degraded",
                "version": __version__,
                "driver": self.spec.driver,
                "rig": self.spec.name,
                "driver_error": self.driver_error,
                "n_wires": self.rig.n_wires,
                "sim_speed": self.settings.sim_speed,
                "safety": {
                    "tripped": self.view.tripped is not None,
                    "reason": self.view.tripped,
                    "max_temperature_C": self.settings.max_temperature_C,
                    "duty_limit": self.settings.duty_limit,
                },
                "run_id": self.run_id,
                "loop": {
                    "rate_hz": self.settings.loop_rate_hz,
                    "ticks": int(stats.get("ticks", 0)),
                    "late_ticks": int(stats.get("late_ticks", 0)),
                    "lateness_us": {k: float(stats.get(k, 0.0)) for k in ("p50", "p99", "p999", "max")},
                    "realtime": self.view.realtime,
                    "restarts": self.view.restarts,
                    "pid": self.link.pid,
                    "events_dropped": int(stats.get("events_dropped", 0)),
                    "gc_max_us": float(stats.get("gc_max_us", 0.0)),
                    "sim_clock": sim_clock_health(self.settings.sim_speed, stats)
                    if self.spec.driver == "sim"
                    else None,
                },
                "latest": self.view.last_row,
            }


def row_dict(row: np.void) -> dict[str, Any]:
    """A ring row as JSON-ready values (NaN as None)."""
    out: dict[str, Any] = {}
    for name in row.dtype.names or ():
        v = row[name]
        if isinstance(v, np.ndarray):
            out[name] = [None if isinstance(x, float) and math.isnan(x) else x.item() for x in v]
        else:
            item = v.item()
            out[name] = None if isinstance(item, float) and math.isnan(item) else item
    return out
