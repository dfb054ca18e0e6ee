"""The instrument: the backend's side of the loop process.

It starts the loop process and supervises it (a loop that dies is restarted
latched-off); runs a pump thread that drains the telemetry ring and the event
queue, records the active run's rows into its HDF5 file (flushed at least
twice a second) and hands batches to listeners (the WebSocket hub); keeps the
index of trajectories and runs; queues runs; and on start-up marks runs that
a killed server left unfinished as incomplete, repairing their files.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import multiprocessing as mp
import os
import shutil
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smalab.backend import __version__
from smalab.backend.calibration.constitutive_fit import correct_lag
from smalab.backend.calibration.experiment import (
    PlannedSegment,
    feedforward_line,
    fit_constitutive_run,
    fit_thermal_run,
    operating_range,
    thermal_plan,
)
from smalab.backend.calibration.figures import constitutive_figure, thermal_figures
from smalab.backend.calibration.store import CalibrationStore, jsonable, slug
from smalab.backend.calibration.thermal_fit import to_thermal_params
from smalab.backend.control.controllers import ControllerName
from smalab.backend.control.feedforward import Eq13
from smalab.backend.control.model import ModelGains
from smalab.backend.control.paper import PaperGains
from smalab.backend.control.program import ProgramOptions
from smalab.backend.errors import Conflict, InstrumentError, Invalid, NotFound, Unavailable
from smalab.backend.headless import period_ticks
from smalab.backend.loop import messages as m
from smalab.backend.loop.channel import EventChannel
from smalab.backend.loop.process import LoopConfig, loop_main
from smalab.backend.loop.ring import TelemetryRing
from smalab.backend.loop.safety import SafetyLimits
from smalab.backend.rigfile import RigSpec
from smalab.backend.runtable import RunTable
from smalab.backend.settings import Settings
from smalab.backend.storage import runfile
from smalab.backend.storage.index import FINAL_STATES, Index, RunRow, TrajectoryRow
from smalab.backend.trajectories import RigLimits, Sampled, Trajectory, TrajectoryError, parse_json, sample
from smalab.sim.params import ThermalParams, WireParams

log = logging.getLogger("smalab")

RING_CAPACITY = 1 << 16  # rows: 131 s at 500 Hz, 6.5 s at 20x speed
PUMP_S = 0.02  # the pump's period: telemetry batches about 50 times a second
FLUSH_S = 0.5  # the run file is flushed at least this often


Listener = Callable[[str, Any], None]  # ("telemetry", rows) | ("event", Event)


@dataclass
class LoopView:
    """What the backend knows of the loop, from its events."""

    ready: bool = False
    tripped: str | None = None
    run_id: int | None = None
    stats: dict[str, Any] = field(default_factory=dict)
    realtime: dict[str, bool] = field(default_factory=dict)
    restarts: int = 0
    last_row: dict[str, Any] = field(default_factory=dict)


@dataclass
class _Recording:
    run_id: int
    writer: runfile.RunWriter
    tick0: int
    start_s: float | None
    end_event: m.Event | None = None


class Instrument:
    def __init__(self, settings: Settings, spec: RigSpec | None = None) -> None:
        if spec is None:
            spec, settings = settings.rig_spec()
        self.settings = settings
        self.spec = spec
        self.storage = Path(settings.storage_dir)
        self.storage.mkdir(parents=True, exist_ok=True)
        (self.storage / "runs").mkdir(exist_ok=True)
        self.index = Index(self.storage / "index.sqlite")
        self.rig = spec.rig
        self.model_wire = spec.model_wire
        self.calibrations = CalibrationStore(self.storage / "calibrations" / slug(spec.name))
        self.calibration_version: int | None = None
        self.plant = spec.plant
        self.sensing_wire = spec.model_wire  # the wire force sensing inverts (a constitutive fit, if any)
        self.sensing_param_sd: dict[str, float] = {}
        self.limits = RigLimits.for_rig(
            self.rig, self.model_wire, settings.max_temperature_C, settings.period_ms
        )
        self.per = period_ticks(settings.period_ms, self.rig.tick_s)
        self.paper_gains = PaperGains()
        self.model_gains = ModelGains()
        self.view = LoopView()
        self._lock = threading.RLock()
        self._listeners: list[Listener] = []
        self._rec: _Recording | None = None
        self._held: dict[int, list[NDArray[np.void]]] = {}
        self._pending_events: list[m.Event] = []
        self._ctx = mp.get_context("spawn")
        self._proc: Any = None
        self._cmd: Any = None
        self._events: EventChannel | None = None
        self._ring: TelemetryRing | None = None
        self._pos = 0
        self._last_tick = -1
        self._stop = threading.Event()
        self._pump: threading.Thread | None = None
        self._ready = threading.Event()
        self._last_flush = time.monotonic()
        self._pending_start: tuple[int, dict[str, Any]] | None = None
        self._last_spawn = 0.0
        self._closing = False
        self.driver_error: str | None = None  # why the driver would not open, if it would not
        self._calibrating = threading.Lock()
        self._use_calibration(self.calibrations.active)

    # -- life ------------------------------------------------------------
    def loop_config(self, start_tripped: str | None = None) -> LoopConfig:
        s = self.settings
        return LoopConfig(
            rig=self.rig,
            driver=self.spec.driver,
            serial=self.spec.serial,
            s626=self.spec.s626,
            sim_speed=s.sim_speed,
            period_ms=s.period_ms,
            limits=SafetyLimits(max_temperature_C=s.max_temperature_C, duty_limit=s.duty_limit),
            seed=s.sim_seed,
            watchdog_ms=s.watchdog_ms,
            realtime=s.realtime,
            allow_test_commands=s.allow_test_commands,
            parent_pid=os.getpid(),
            start_tripped=start_tripped,
        )

    def start(self) -> None:
        self.recover()
        self._ring = TelemetryRing.create(self.rig.n_wires, RING_CAPACITY)
        self._spawn(None)
        self._pump = threading.Thread(target=self._pump_loop, name="smalab-pump", daemon=True)
        self._pump.start()
        if not self._ready.wait(60.0):
            raise RuntimeError("the loop process did not start within 60 s")
        if self.driver_error is not None:
            raise RuntimeError(f"the rig's driver could not start: {self.driver_error}")

    def _spawn(self, start_tripped: str | None) -> None:
        assert self._ring is not None
        self._last_spawn = time.monotonic()
        parent, child = self._ctx.Pipe()
        if self._events is not None:
            self._events.close()
        self._events = EventChannel(self._ctx)
        self._cmd = parent
        self._proc = self._ctx.Process(
            target=loop_main,
            args=(self.loop_config(start_tripped), child, self._events, self._ring.name, RING_CAPACITY),
            name="smalab-loop",
            daemon=True,
        )
        self._proc.start()
        child.close()

    def close(self) -> None:
        self._closing = True
        with contextlib.suppress(Exception):
            self.send(m.Shutdown())
        if self._proc is not None:
            self._proc.join(5.0)
            if self._proc.is_alive():
                self._proc.kill()
                self._proc.join(2.0)
        time.sleep(PUMP_S * 3)
        self._stop.set()
        if self._pump is not None:
            self._pump.join(5.0)
        with self._lock:
            if self._rec is not None:
                self._finish(self._rec, "incomplete", "the server stopped during the run")
        if self._ring is not None:
            self._ring.close()
        self.index.close()

    def send(self, cmd: m.Command) -> None:
        with self._lock:
            if self._cmd is None:
                raise Unavailable("the control loop is not running")
            self._cmd.send(cmd)

    def subscribe(self, listener: Listener) -> Callable[[], None]:
        with self._lock:
            self._listeners.append(listener)

        def unsubscribe() -> None:
            with self._lock, contextlib.suppress(ValueError):
                self._listeners.remove(listener)

        return unsubscribe

    def _notify(self, kind: str, payload: Any) -> None:
        for listener in list(self._listeners):
            try:
                listener(kind, payload)
            except Exception:  # a broken listener must not stop the pump
                log.exception("telemetry listener failed")

    # -- recovery ----------------------------------------------------------
    def recover(self) -> None:
        """Runs a killed server left unfinished: incomplete, files repaired."""
        for run in self.index.unfinished():
            path = Path(run.path)
            metrics = None
            if run.state == "running" and path.exists():
                try:
                    attrs = {"state": "incomplete", "reason": "the server stopped during the run"}
                    runfile.repair(path, attrs)
                    metrics = self._metrics_from_file(path)
                except Exception as exc:  # a file we cannot read is reported, not hidden
                    log.error("run %s: file %s could not be repaired: %s", run.id, path, exc)
            reason = (
                "the server stopped during the run" if run.state == "running" else "the server stopped first"
            )
            self.index.update_run(run.id, state="incomplete", reason=reason, metrics=metrics)
            if run.purpose == "calibration_thermal" and run.job is not None:
                self.index.update_run(run.id, job={**run.job, "state": "incomplete", "error": reason})
        for run in self.index.runs():  # a fit the server died in: fit it again
            if run.purpose == "calibration_thermal" and run.job and run.job.get("state") == "fitting":
                threading.Thread(target=self._fit_thermal_job, args=(run.id,), daemon=True).start()

    # -- trajectories ------------------------------------------------------
    def check_trajectory(self, spec: dict[str, Any]) -> tuple[Trajectory, Sampled]:
        """Parse, validate and sample (raises TrajectoryError)."""
        traj = parse_json(spec)
        return traj, sample(traj, self.limits)

    def add_trajectory(self, spec: dict[str, Any]) -> tuple[TrajectoryRow, Sampled]:
        traj, sampled = self.check_trajectory(spec)
        data = traj.model_dump(exclude_none=True)
        tid = self.index.add_trajectory(traj.name, traj.kind, sampled.duration_s, data)
        row = self.index.trajectory(tid)
        assert row is not None
        return row, sampled

    def sampled(self, row: TrajectoryRow) -> Sampled:
        return sample(parse_json(row.spec), self.limits)

    # -- runs --------------------------------------------------------------
    def path_for(self, rid: int) -> Path:
        return self.storage / "runs" / f"run-{rid:06d}.h5"

    def create_run(
        self,
        trajectory_id: int,
        controller: ControllerName,
        paper: PaperGains | None,
        model: ModelGains | None,
        seed: int | None,
        preheat: bool,
        purpose: str = "run",
        job: dict[str, Any] | None = None,
    ) -> RunRow:
        row = self.index.trajectory(trajectory_id)
        if row is None:
            raise NotFound(f"no trajectory {trajectory_id}")
        try:
            ref = self.sampled(row)
        except TrajectoryError as exc:  # the rig's limits changed since the upload
            raise Invalid(f"trajectory {trajectory_id} no longer fits this rig: {exc}") from None
        with self._lock:
            if self.view.tripped is not None:
                raise Conflict(f"the rig is tripped ({self.view.tripped}); reset first")
            gains = {"paper": asdict(paper or self.paper_gains), "model": asdict(model or self.model_gains)}
            rid = self.index.add_run(
                trajectory_id, controller, seed, preheat, ref.duration_s, gains, self.path_for, purpose, job
            )
            self._start_next()
        run = self.index.run(rid)
        assert run is not None
        return run

    def _max_width_ms(self) -> float:
        """The widest pulse the controllers may ask for: a tick under the duty limit (ms)."""
        return (math.floor(self.settings.duty_limit * self.per) - 1) * self.rig.tick_s * 1000.0

    def _start_next(self) -> None:
        """Start the oldest queued run if the rig is free."""
        with self._lock:
            if self.view.run_id is not None or self._rec is not None or self.view.tripped is not None:
                return
            queued = [r for r in self.index.runs() if r.state == "queued"]
            if not queued:
                return
            run = queued[0]
            traj = self.index.trajectory(run.trajectory_id)
            if traj is None:
                self.index.update_run(run.id, state="stopped", reason="its trajectory was deleted")
                return self._start_next()
            ref = self.sampled(traj)
            refs = (ref,) * self.rig.n_wires
            if run.purpose == "calibration_thermal" and self.rig.n_wires > 1:
                # Identify wire 0 alone: the others stay off (and out of its share of the period).
                off = {**traj.spec, "segments": [{**seg, "width_ms": 0.0} for seg in traj.spec["segments"]]}
                refs = (ref,) + (sample(parse_json(off), self.limits),) * (self.rig.n_wires - 1)
            paper = PaperGains(**run.gains["paper"])
            model = ModelGains(**run.gains["model"])
            options = ProgramOptions(
                controller=run.controller,  # type: ignore[arg-type]
                preheat=run.preheat,
                max_width_ms=self._max_width_ms(),
            )
            seed = run.seed if run.seed is not None else self.settings.sim_seed
            self.view.run_id = run.id  # claimed until the loop says started / refused
            self.index.update_run(
                run.id, state="running", started_s=time.time(), calibration_version=self.calibration_version
            )
            attrs = {
                "run_id": run.id,
                "version": __version__,
                "controller": run.controller,
                "seed": seed,
                "preheat": int(run.preheat),
                "created": time.time(),
                "trajectory": traj.spec,
                "gains": run.gains,
                "purpose": run.purpose,
                "calibration_version": self.calibration_version
                if self.calibration_version is not None
                else 0,
                "plant": asdict(self.plant),
                "config": {
                    "settings": self.settings.model_dump(mode="json", exclude={"auth_token"}),
                    "rig": asdict(self.rig),
                    "model_wire": asdict(self.model_wire),
                    "period_ms": self.settings.period_ms,
                },
            }
            self._pending_start = (run.id, attrs)
            self.send(m.StartRun(run.id, refs, options, paper, model, seed, plant=self.plant))

    def stop_run(self, rid: int) -> RunRow:
        run = self.index.run(rid)
        if run is None:
            raise NotFound(f"no run {rid}")
        if run.state == "queued":
            self.index.update_run(
                rid, state="stopped", reason="stopped before it started", ended_s=time.time()
            )
        elif run.state == "running":
            self.send(m.StopRun(rid))
        else:
            raise Conflict(f"run {rid} is already {run.state}")
        out = self.index.run(rid)
        assert out is not None
        return out

    def wait_run(self, rid: int, timeout_s: float) -> RunRow:
        """Block until the run is in a final state (for scripts and tests)."""
        end = time.monotonic() + timeout_s
        while True:
            run = self.index.run(rid)
            if run is None:
                raise NotFound(f"no run {rid}")
            if run.state in FINAL_STATES or time.monotonic() > end:
                return run
            time.sleep(0.05)

    def run_table(self, run: RunRow) -> RunTable:
        """The run's per-tick table, from its file."""
        path = Path(run.path)
        if not path.exists():
            raise NotFound(f"run {run.id} has no data yet")
        return self._file_table(path)[0]

    def _file_table(self, path: Path, start_s: float | None = None) -> tuple[RunTable, tuple[Sampled, ...]]:
        """A run file as its table, with the trajectory it carries (its own copy)."""
        attrs, cols, _ = runfile.read(path)
        refs = (sample(parse_json(_json(attrs["trajectory"])), self.limits),) * self.rig.n_wires
        start = start_s if start_s is not None else float(attrs.get("start_s", math.nan))
        return self._table(cols, refs, start), refs

    def _table(self, cols: dict[str, NDArray[Any]], refs: tuple[Sampled, ...], start_s: float) -> RunTable:
        t_s = cols["t_s"]
        if math.isnan(start_s):  # unfinished: fall back on the recorded clock
            ok = cols["t_traj_s"] >= 0
            start_s = float(t_s[ok][0] - cols["t_traj_s"][ok][0]) if ok.any() else 0.0
        return RunTable.build(
            t_s=t_s,
            start_s=start_s,
            refs=refs,
            switch=cols["switch"].astype(np.bool_),
            T_meas_C=cols["T_meas_C"],
            T_true_C=cols["T_true_C"],
            encoder_counts=cols["encoder_counts"],
            period_ticks=self.per,
            rig=self.rig,
            model_wire=self.model_wire,
        )

    def _metrics_from_file(self, path: Path, start_s: float | None = None) -> list[dict[str, Any]] | None:
        table, refs = self._file_table(path, start_s)
        if len(table.t_s) == 0:
            return None
        return [mt.to_dict() for mt in table.metrics(refs)]

    # -- gains, safety ------------------------------------------------------
    def set_gains(self, paper: PaperGains, model: ModelGains) -> None:
        self.send(m.SetGains(paper, model))
        with self._lock:
            self.paper_gains, self.model_gains = paper, model

    def estop(self, source: str) -> None:
        self.send(m.EStop(source))

    def reset(self) -> None:
        self.send(m.Reset())

    # -- the pump ------------------------------------------------------------
    def _pump_loop(self) -> None:
        while not self._stop.is_set():
            try:
                self._pump_once()
            except Exception:
                log.exception("telemetry pump failed; carrying on")
            time.sleep(PUMP_S)

    def _drain_events(self) -> list[m.Event]:
        return self._events.drain() if self._events is not None else []

    def _pump_once(self) -> None:
        assert self._ring is not None
        events = self._drain_events()
        rows, self._pos, lost = self._ring.read_since(self._pos)
        if lost:
            log.warning("telemetry ring overran: %d rows lost", lost)
        with self._lock:
            if len(rows):
                self._last_tick = int(rows["tick"][-1])
                self.view.last_row = _row_dict(rows[-1])
            for ev in events:
                self._on_event(ev)
            self._record(rows)
            self._finish_ready()
            if self._rec is not None and time.monotonic() - self._last_flush >= FLUSH_S:
                self._rec.writer.flush()
                self._last_flush = time.monotonic()
                self._progress()
            self._supervise()
        if len(rows):
            self._notify("telemetry", rows)
        for ev in events:
            self._notify("event", ev)

    def _on_event(self, ev: m.Event) -> None:
        kind = ev.kind
        if kind == "loop_ready":
            self.view.realtime = {k: bool(ev.data.get(k)) for k in ("sched_fifo", "mlock")}
            if ev.data.get("tripped"):
                self.view.tripped = str(ev.data["tripped"])
        elif kind == "driver_open":
            self.view.ready = True
            self.driver_error = None
            self._ready.set()
        elif kind == "driver_failed":
            self.driver_error = str(ev.data.get("message"))
            log.error("the rig's driver could not start: %s", self.driver_error)
            self._ready.set()
        elif kind == "stats":
            self.view.stats = dict(ev.data)
        elif kind == "tripped":
            self.view.tripped = str(ev.data.get("reason"))
            for run in self.index.runs():  # a trip cancels the queue: nothing starts by itself after
                if run.state == "queued":
                    self.index.update_run(
                        run.id, state="stopped", reason=f"cancelled: the rig tripped ({self.view.tripped})"
                    )
        elif kind == "reset":
            self.view.tripped = None
            self._start_next()
        elif kind == "run_started" and ev.run_id is not None:
            assert self._pending_start is not None and self._pending_start[0] == ev.run_id
            rid, attrs = self._pending_start
            writer = runfile.RunWriter(self.path_for(rid), self.rig.n_wires, attrs, ev.tick, self.rig.tick_s)
            start_s = None if attrs["preheat"] else 0.0
            self._rec = _Recording(rid, writer, ev.tick, start_s)
            self._last_flush = time.monotonic()
            held = self._held.pop(rid, [])
            for chunk in held:
                writer.append(chunk)
        elif kind == "preheat_done" and self._rec is not None and ev.run_id == self._rec.run_id:
            self._rec.start_s = float(ev.data["start_s"])
        elif kind == "run_ended" and self._rec is not None and ev.run_id == self._rec.run_id:
            self._rec.end_event = ev
        elif kind == "refused" and ev.run_id is not None:
            self.index.update_run(ev.run_id, state="stopped", reason=str(ev.data.get("reason")))
            if self.view.run_id == ev.run_id:
                self.view.run_id = None
                self._start_next()
        elif kind == "loop_error":
            log.error("the control loop failed:\n%s", ev.data.get("traceback"))
        if kind == "gains_applied":
            self.paper_gains = PaperGains(**ev.data["paper"])
            self.model_gains = ModelGains(**ev.data["model"])
        if self._rec is not None and (ev.run_id == self._rec.run_id or kind in ("tripped", "reset")):
            self._rec.writer.event(
                {"kind": kind, "tick": ev.tick, "t_s": ev.t_s, "wall_s": ev.wall_s, **ev.data}
            )

    def _record(self, rows: NDArray[np.void]) -> None:
        if not len(rows):
            return
        ids = rows["run_id"]
        for rid in np.unique(ids[ids != 0]):
            chunk = rows[ids == rid]
            if self._rec is not None and self._rec.run_id == int(rid):
                self._rec.writer.append(chunk)
            else:  # rows that came before their run_started event
                self._held.setdefault(int(rid), []).append(chunk)

    def _finish_ready(self) -> None:
        rec = self._rec
        if rec is None or rec.end_event is None or self._last_tick < rec.end_event.tick:
            return
        ev = rec.end_event
        self._finish(rec, str(ev.data.get("state", "complete")), ev.data.get("reason"))

    def _finish(self, rec: _Recording, state: str, reason: str | None) -> None:
        rec.writer.flush()
        metrics: list[dict[str, Any]] | None = None
        try:
            metrics = self._metrics_from_file(rec.writer.path, rec.start_s)
        except Exception:
            log.exception("run %s: figures could not be computed", rec.run_id)
        final: dict[str, Any] = {"state": state, "reason": reason or ""}
        if rec.start_s is not None:
            final["start_s"] = rec.start_s
        if metrics is not None:
            final["metrics"] = metrics
        rec.writer.close(final)
        self.index.update_run(
            rec.run_id,
            state=state,
            reason=reason,
            ended_s=time.time(),
            metrics=metrics,
            progress=1.0 if state == "complete" else self._progress_of(rec),
        )
        self._rec = None
        self.view.run_id = None
        run = self.index.run(rec.run_id)
        if run is not None and run.purpose == "calibration_thermal" and run.job is not None:
            if state == "complete":
                self.index.update_run(run.id, job={**run.job, "state": "fitting"})
                threading.Thread(target=self._fit_thermal_job, args=(run.id,), daemon=True).start()
            else:
                self.index.update_run(run.id, job={**run.job, "state": state, "error": reason or state})
        self._start_next()

    def _progress_of(self, rec: _Recording) -> float:
        run = self.index.run(rec.run_id)
        if run is None or rec.start_s is None or run.duration_s <= 0:
            return 0.0
        elapsed = (self._last_tick - rec.tick0) * self.rig.tick_s - rec.start_s
        return float(min(max(elapsed / run.duration_s, 0.0), 1.0))

    def _progress(self) -> None:
        if self._rec is not None:
            self.index.update_run(self._rec.run_id, progress=self._progress_of(self._rec))

    def _supervise(self) -> None:
        """A dead loop process: the run ends tripped, a new loop starts latched off."""
        if self._proc is None or self._proc.is_alive() or self._closing:
            return
        if time.monotonic() - self._last_spawn < 2.0:
            return  # a loop that dies at once is not restarted in a tight circle
        code = self._proc.exitcode
        reason = f"the control loop process died (exit code {code}); restarted with outputs off"
        log.error(reason)
        if self._rec is not None:
            self._finish(self._rec, "tripped", reason)
        self.view.tripped = reason
        self.view.restarts += 1
        self.view.ready = False
        self._spawn(reason)

    # -- calibration ----------------------------------------------------------
    def _use_calibration(self, version: int | None) -> None:
        """Make a calibration version (None: the rig file's values) the one the
        controllers' feed-forward and the force sensing use from the next run on."""
        base = self.spec.plant
        record = self.calibrations.get(version) if version is not None else None
        plant, wire, sds = base, self.spec.model_wire, {}
        if record is not None:
            th = record.get("thermal")
            if th is not None:
                plant = replace(
                    base,
                    ambient_C=th["ambient_C"],
                    sensor_lag_s=th["lag_s"],
                    thermal=ThermalParams(**th["params"]),
                    eq13=Eq13(th["eq13_slope_A2_per_C"], th["eq13_intercept_A2"]),
                )
            con = record.get("constitutive")
            if con is not None:
                wire = WireParams(**con["wire"])
                sds = {k: float(v) for k, v in con["sd"].items() if v}
        with self._lock:
            self.calibration_version = version if record is not None else None
            self.plant, self.sensing_wire, self.sensing_param_sd = plant, wire, sds

    def activate_calibration(self, version: int | None) -> dict[str, Any] | None:
        if version is not None and self.calibrations.get(version) is None:
            raise NotFound(f"no calibration version {version}")
        self.calibrations.activate(version)
        self._use_calibration(version)
        return self.calibrations.get(version) if version is not None else None

    def _new_calibration(
        self, part: str, content: dict[str, Any], figures: Callable[[Path], list[str]]
    ) -> int:
        """A new version: this part refitted, the other parts carried over from the active one."""
        with self._calibrating:  # one at a time: each carries over the one before it
            return self._new_calibration_locked(part, content, figures)

    def _new_calibration_locked(
        self, part: str, content: dict[str, Any], figures: Callable[[Path], list[str]]
    ) -> int:
        active = self.calibrations.get(self.calibration_version) if self.calibration_version else None
        version, folder = self.calibrations.new_version()
        names = figures(folder)
        if active is not None and self.calibration_version is not None:  # the other part's figures too
            parent = self.calibrations.folder_for(self.calibration_version)
            for name in active.get("figures", []):
                if name not in names and (parent / name).exists():
                    shutil.copy2(parent / name, folder / name)
                    names.append(name)
        record: dict[str, Any] = {
            "rig": self.spec.name,
            "parent_version": self.calibration_version,
            "thermal": (active or {}).get("thermal"),
            "constitutive": (active or {}).get("constitutive"),
            "figures": sorted(names),
        }
        record[part] = content
        self.calibrations.write(version, record)
        self.activate_calibration(version)
        return version

    def start_thermal_calibration(
        self, widths_ms: list[float] | None, idle_s: float, hold_s: float, cool_s: float
    ) -> RunRow:
        """The identification of section 3.1 as one open-loop run, fitted when it completes."""
        latest = self.view.last_row or {}
        T_now = [t for t in latest.get("T_meas_C", []) if isinstance(t, float) and math.isfinite(t)]
        ambient = max([self.plant.ambient_C, *T_now])  # plan for the room as it is, never cooler
        try:
            plan = thermal_plan(
                current_A=self.rig.current_A,
                period_ms=self.settings.period_ms,
                tick_ms=self.rig.tick_s * 1000.0,
                ambient_C=ambient,
                max_temperature_C=self.settings.max_temperature_C,
                widths_ms=widths_ms,
                idle_s=idle_s,
                hold_s=hold_s,
                cool_s=cool_s,
                prior=self.plant.thermal,
                max_width_ms=self._max_width_ms(),
            )
        except ValueError as exc:
            raise Invalid(str(exc)) from None
        if self.view.tripped is not None:
            raise Conflict(f"the rig is tripped ({self.view.tripped}); reset first")
        traj, _ = self.add_trajectory(plan.spec)
        job = {"kind": "thermal", "state": "queued", "segments": jsonable(plan.segments), "version": None,
               "error": None}  # fmt: skip
        try:
            return self.create_run(
                traj.id, "paper", None, None, None, False, purpose="calibration_thermal", job=job
            )
        except InstrumentError:
            self.index.delete_trajectory(traj.id)  # a refused start leaves nothing behind
            raise

    def _fit_thermal_job(self, rid: int) -> None:
        run = self.index.run(rid)
        assert run is not None and run.job is not None
        job = dict(run.job)
        try:
            table = self.run_table(run)
            plan = tuple(PlannedSegment(**seg) for seg in job["segments"])
            T = table.T_meas_C[:, 0]
            result = fit_thermal_run(
                table.t_traj_s,
                T,
                plan,
                R_ohm=self.plant.thermal.R_ohm,
                current_A=self.rig.current_A,
                period_ms=self.settings.period_ms,
                tick_s=self.rig.tick_s,
                configured_ambient_C=self.spec.plant.ambient_C,
                prior=self.plant.thermal,
            )
            fit = result.fit
            params = to_thermal_params(fit, self.plant.thermal)
            lo, hi = operating_range(self.model_wire, self.settings.max_temperature_C)
            ff_slope, ff_intercept = feedforward_line(params, fit.ambient_C, self.rig.current_A, lo, hi)
            content = {
                "source_run_id": rid,
                "params": {k: v for k, v in asdict(params).items() if k != "power_window_s"},
                "a2_sd_per_s": fit.a2_sd_per_s,
                "lag_s": fit.lag_s,
                "lag_sd_s": fit.lag_sd_s,
                "ambient_C": fit.ambient_C,
                "ambient_sd_C": fit.ambient_sd_C,
                "ambient_offset_C": fit.ambient_offset_C,
                # the feed-forward's line (the paper controller's dt_h): the chord over the operating range
                "eq13_slope_A2_per_C": ff_slope,
                "eq13_intercept_A2": ff_intercept,
                "eq13_range_C": [lo, hi],
                # the least-squares line through the plan's points (Fig. 12), with its sds
                "eq13_fit_slope_A2_per_C": fit.eq13_slope_A2_per_C,
                "eq13_slope_sd_A2_per_C": fit.eq13_slope_sd_A2_per_C,
                "eq13_fit_intercept_A2": fit.eq13_intercept_A2,
                "eq13_intercept_sd_A2": fit.eq13_intercept_sd_A2,
                "a1_form": fit.a1.form,
                "a1_reason": fit.a1.reason,
                "a1_sd": {
                    "c1": fit.a1.c1_sd,
                    "k1_per_A2": fit.a1.k1_sd_per_A2,
                    "c2": fit.a1.c2_sd,
                    "k2_per_A2": fit.a1.k2_sd_per_A2,
                },  # fmt: skip
                "a2_consistent": fit.a2_check.consistent,
                "points": {
                    "x_A2": fit.x_A2,
                    "rise_C": fit.rise_C,
                    "rise_sd_C": fit.rise_sd_C,
                    "a1": fit.a1_points,
                    "a1_sd": fit.a1_points_sd,
                },  # fmt: skip
                "segments": jsonable(result.segments),
            }
            prior = self.plant.thermal

            def figures(folder: Path) -> list[str]:
                ff = (ff_slope, ff_intercept)
                return thermal_figures(folder, result, plan, table.t_traj_s, T, params, prior, ff)

            version = self._new_calibration("thermal", jsonable(content), figures)
            job.update(state="done", version=version)
        except Exception as exc:  # a fit that fails says why; the run's data stays
            log.exception("thermal calibration of run %s failed", rid)
            job.update(state="failed", error=f"{type(exc).__name__}: {exc}")
        self.index.update_run(rid, job=job)

    def calibrate_constitutive(self, rid: int) -> dict[str, Any]:
        """Fit Tanaka and Liang-Rogers to a finished run with an encoder (Fig. 7)."""
        run = self.index.run(rid)
        if run is None:
            raise NotFound(f"no run {rid}")
        if run.state in ("queued", "running"):
            raise Conflict(f"run {rid} is {run.state}; fit it when it has finished")
        table = self.run_table(run)
        t, T, eps = table.t_s, table.T_meas_C[:, 0], table.strain_measured[:, 0]
        try:
            cmp = fit_constitutive_run(t, T, eps, self.rig.load, self.plant.sensor_lag_s, self.sensing_wire)
        except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
            raise Invalid(f"run {rid}: {exc}") from None
        best = cmp.tanaka if cmp.better == "tanaka" else cmp.liang_rogers

        def law(fit: Any) -> dict[str, Any]:
            return {
                "residual_rms": fit.residual_rms,
                "aic": fit.aic,
                "params": {
                    k: {"value": p.value, "sd": p.sd, "fitted": p.fitted, "note": p.note}
                    for k, p in fit.params.items()
                },  # fmt: skip
            }

        content = {
            "source_run_id": rid,
            "better": cmp.better,
            "delta_aic": cmp.delta_aic,
            "summary": cmp.summary,
            "tanaka": law(cmp.tanaka),
            "liang_rogers": law(cmp.liang_rogers),
            "wire": asdict(best.wire),
            "sd": {k: p.sd for k, p in best.params.items() if p.fitted},
        }
        T_fit = correct_lag(t, T, self.plant.sensor_lag_s)
        ok = np.isfinite(T_fit) & np.isfinite(eps)
        sigma = float(self.rig.load.sigma_MPa)

        def figures(folder: Path) -> list[str]:
            return constitutive_figure(folder, cmp, T_fit[ok], eps[ok], sigma)

        version = self._new_calibration("constitutive", jsonable(content), figures)
        record = self.calibrations.get(version)
        assert record is not None
        return record

    # -- health -------------------------------------------------------------
    def health(self) -> dict[str, Any]:
        with self._lock:
            stats = self.view.stats
            return {
                "status": "ok"
                if self.view.ready and self._proc is not None and self._proc.is_alive()
                else "degraded",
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
                "run_id": self.view.run_id,
                "loop": {
                    "rate_hz": self.settings.loop_rate_hz,
                    "ticks": int(stats.get("ticks", 0)),
                    "late_ticks": int(stats.get("late_ticks", 0)),
                    "lateness_us": {k: float(stats.get(k, 0.0)) for k in ("p50", "p99", "p999", "max")},
                    "realtime": self.view.realtime,
                    "restarts": self.view.restarts,
                    "pid": self._proc.pid if self._proc is not None else None,
                },
                "latest": self.view.last_row,
            }


def _json(value: Any) -> Any:
    """An attribute stored as JSON text, decoded."""
    return json.loads(value) if isinstance(value, str) else value


def _row_dict(row: np.void) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name in row.dtype.names or ():
        v = row[name]
        if isinstance(v, np.ndarray):
            out[name] = [None if isinstance(x, float) and math.isnan(x) else x.item() for x in v]
        else:
            item = v.item()
            out[name] = None if isinstance(item, float) and math.isnan(item) else item
    return out
