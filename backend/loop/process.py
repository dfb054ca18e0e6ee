"""The loop process: every tick read the driver, check safety, set the PWM
outputs, record. Runs in its own OS process (the GIL of a busy web server
would make a thread late by milliseconds); paced by sleep-then-spin against
absolute deadlines; SCHED_FIFO and locked memory where the OS permits.

`Loop.step()` is one tick and needs no clock beyond the one passed in, so
tests drive it directly; `loop_main` is the process's entry point.
"""

from __future__ import annotations

import contextlib
import ctypes
import gc
import math
import os
import signal
import time
import traceback
from dataclasses import asdict, dataclass, field
from multiprocessing.connection import Connection
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from smalab.backend.control.controllers import PlantKnowledge
from smalab.backend.control.model import ModelGains
from smalab.backend.control.paper import PaperGains
from smalab.backend.control.program import PreheatTimeout, RunProgram
from smalab.backend.control.schedule import lay_windows
from smalab.backend.headless import period_ticks
from smalab.backend.loop import messages as m
from smalab.backend.loop.ring import PREHEATING, RUNNING, TRIPPED, TelemetryRing
from smalab.backend.loop.safety import SafetyLimits, SafetyMonitor
from smalab.backend.loop.timing import Lateness, wait_until
from smalab.hardware.driver import Driver
from smalab.hardware.s626_driver import S626Config
from smalab.hardware.serial_driver import SerialConfig
from smalab.sim.params import RigParams


class EventSink(Protocol):
    def put(self, event: m.Event) -> None: ...


@dataclass(frozen=True)
class LoopConfig:
    rig: RigParams = field(default_factory=RigParams)
    driver: str = "sim"
    serial: SerialConfig | None = None  # driver "serial"
    s626: S626Config | None = None  # driver "s626"
    sim_speed: float = 1.0
    period_ms: float = 200.0
    limits: SafetyLimits = field(default_factory=SafetyLimits)
    seed: int = 0
    watchdog_ms: float = 50.0
    realtime: bool = True
    allow_test_commands: bool = False
    stats_every_s: float = 0.5  # wall seconds between stats events
    parent_pid: int | None = None
    start_tripped: str | None = None  # a restarted loop comes up latched off

    @property
    def tick_s(self) -> float:
        return self.rig.tick_s

    @property
    def rate_hz(self) -> float:
        return 1.0 / self.rig.tick_s


def make_driver(cfg: LoopConfig) -> Driver:
    if cfg.driver == "sim":
        from smalab.hardware.sim_driver import SimDriver

        return SimDriver(cfg.rig, seed=cfg.seed, watchdog_ms=cfg.watchdog_ms)
    if cfg.driver == "serial":
        from smalab.hardware.serial_driver import SerialDriver

        if cfg.serial is None:
            raise ValueError("driver serial without its configuration")
        return SerialDriver(cfg.serial)
    if cfg.driver == "s626":
        from smalab.hardware.s626_driver import S626Driver

        if cfg.s626 is None:
            raise ValueError("driver s626 without its configuration")
        return S626Driver(cfg.s626, watchdog_ms=cfg.watchdog_ms)
    raise ValueError(f"unknown driver {cfg.driver!r}")


class Loop:
    """One tick at a time. Owns the driver, the safety monitor, the active run."""

    def __init__(self, cfg: LoopConfig, driver: Driver, ring: TelemetryRing, events: EventSink) -> None:
        self.cfg = cfg
        self.driver = driver
        self.ring = ring
        self.events = events
        self.n = cfg.rig.n_wires
        self.per = period_ticks(cfg.period_ms, cfg.tick_s)
        self.tick = 0
        self.safety = SafetyMonitor(cfg.limits, self.n, cfg.tick_s)
        self.tripped: str | None = None
        self.paper_gains = PaperGains()
        self.model_gains = ModelGains()
        self._pending_gains: tuple[PaperGains, ModelGains] | None = None
        self.run_id: int | None = None
        self.program: RunProgram | None = None
        self._run_tick0 = 0
        self._pattern: NDArray[np.bool_] = np.zeros((self.per, self.n), dtype=np.bool_)
        self._widths = [0.0] * self.n
        self._T_ref = [math.nan] * self.n
        self._off = [False] * self.n
        self.outputs: list[bool] = list(self._off)
        self.lateness = Lateness()
        self.stalled_until = 0.0

    # -- events --------------------------------------------------------
    def emit(self, kind: str, run_id: int | None = None, **data: Any) -> None:
        self.events.put(m.Event(self.tick, self.tick * self.cfg.tick_s, time.time(), kind, run_id, data))

    # -- commands ------------------------------------------------------
    def handle(self, cmd: m.Command) -> None:
        if isinstance(cmd, m.EStop):
            self.trip(f"emergency stop ({cmd.source})", estop=True)
        elif isinstance(cmd, m.Reset):
            self.reset()
        elif isinstance(cmd, m.StartRun):
            self.start_run(cmd)
        elif isinstance(cmd, m.StopRun):
            if self.run_id == cmd.run_id:
                self.end_run("stopped", "stopped by the operator")
        elif isinstance(cmd, m.SetGains):
            self._pending_gains = (cmd.paper, cmd.model)
            if self.program is None:
                self._apply_gains()
        elif isinstance(cmd, m.Stall):
            if self.cfg.allow_test_commands:
                time.sleep(cmd.ms / 1000.0)
            else:
                self.emit("refused", reason="test commands are disabled")

    def _apply_gains(self) -> None:
        if self._pending_gains is None:
            return
        self.paper_gains, self.model_gains = self._pending_gains
        self._pending_gains = None
        if self.program is not None:
            self.program.set_gains(self.paper_gains, self.model_gains)
        self.emit(
            "gains_applied",
            self.run_id,
            paper=asdict(self.paper_gains),
            model=asdict(self.model_gains),
        )

    def start_run(self, cmd: m.StartRun) -> None:
        if self.tripped is not None:
            self.emit("refused", cmd.run_id, reason=f"tripped: {self.tripped}; reset first")
            return
        if self.run_id is not None:
            self.emit("refused", cmd.run_id, reason=f"run {self.run_id} is running")
            return
        if len(cmd.refs) != self.n:
            self.emit("refused", cmd.run_id, reason=f"{len(cmd.refs)} trajectories for {self.n} wires")
            return
        reset_rig = getattr(self.driver, "reset_rig", None)
        if cmd.seed is not None and callable(reset_rig):
            reset_rig(cmd.seed)
            # A fresh simulated rig, not a jump of the same wire's temperature.
            self.safety = SafetyMonitor(self.cfg.limits, self.n, self.cfg.tick_s)
        self.paper_gains, self.model_gains = cmd.paper_gains, cmd.model_gains
        self._pending_gains = None
        plant = (
            cmd.plant if cmd.plant is not None else PlantKnowledge.for_rig(self.cfg.rig, self.cfg.period_ms)
        )
        self.program = RunProgram(cmd.refs, plant, cmd.options, cmd.paper_gains, cmd.model_gains)
        self.run_id = cmd.run_id
        self._run_tick0 = self.tick
        self.emit("run_started", cmd.run_id, seed=cmd.seed)

    def end_run(self, state: str, reason: str | None = None) -> None:
        if self.run_id is None:
            return
        self.emit("run_ended", self.run_id, state=state, reason=reason)
        self.run_id = None
        self.program = None
        self._pattern[:] = False
        self._widths = [0.0] * self.n
        self._T_ref = [math.nan] * self.n

    def trip(self, reason: str, estop: bool = False) -> None:
        self.outputs = list(self._off)
        self.driver.write(self.outputs)
        if self.tripped is None:
            self.tripped = reason
            self.emit("tripped", self.run_id, reason=reason, estop=estop)
        self.end_run("tripped", reason)

    def reset(self) -> None:
        if self.tripped is None:
            self.emit("reset", note="nothing to reset")
            return
        reading = self.driver.read()
        hot = [T for T in reading.T_C if T > self.cfg.limits.max_temperature_C]
        if hot:
            self.emit("refused", reason=f"still above the limit ({max(hot):.1f} °C); wait for it to cool")
            return
        self.driver.reset_watchdog()
        self.tripped = None
        self.safety = SafetyMonitor(self.cfg.limits, self.n, self.cfg.tick_s)
        self.emit("reset")

    # -- the tick ------------------------------------------------------
    def step(self, commands: list[m.Command], lateness_us: float, wall_s: float) -> None:
        for cmd in commands:
            self.handle(cmd)
        reading = self.driver.read()
        reason = self.safety.check(self.tick, reading, self.outputs)
        if reason is not None and self.tripped is None:
            self.trip(reason)
        flags = 0
        t_traj = math.nan
        if self.program is not None and self.tripped is None:
            k = self.tick - self._run_tick0
            if k % self.per == 0:
                self._apply_gains()
                was_preheating = self.program.preheating
                try:
                    widths = self.program.next_period(reading.T_C)
                except PreheatTimeout as exc:
                    self.end_run("stopped", str(exc))
                    widths = None
                else:
                    if widths is None:
                        self.end_run("complete")
                if widths is not None and self.program is not None:
                    if was_preheating and not self.program.preheating:
                        self.emit("preheat_done", self.run_id, start_s=self.program.start_s)
                    self._widths = widths
                    self._pattern = lay_windows(widths, self.per, self.cfg.tick_s * 1000.0)
                    t = self.program.t_traj_s - self.program.period_s
                    self._T_ref = [
                        r.reference_scalar(max(t, 0.0)) if len(r.T_C) else math.nan for r in self.program.refs
                    ]
            if self.program is not None:
                flags |= RUNNING | (PREHEATING if self.program.preheating else 0)
                pstart = self.program.start_s
                t_now = (self.tick - self._run_tick0) * self.cfg.tick_s
                t_traj = t_now - pstart if pstart is not None else -1.0
                self.outputs = [bool(v) for v in self._pattern[k % self.per]]
            else:
                self.outputs = list(self._off)
        else:
            self.outputs = list(self._off)
        if self.tripped is not None:
            flags |= TRIPPED
        self.driver.write(self.outputs)
        self.driver.kick()
        self.ring.write(
            (
                self.tick,
                self.tick * self.cfg.tick_s,
                wall_s,
                self.run_id or 0,
                t_traj,
                flags,
                lateness_us,
                reading.T_C,
                reading.T_true_C if reading.T_true_C is not None else (math.nan,) * self.n,
                self._T_ref if self.program is not None else (math.nan,) * self.n,
                self._widths if self.program is not None else (0.0,) * self.n,
                self.outputs,
                reading.encoder_counts if reading.encoder_counts is not None else (0,) * self.n,
            )
        )
        self.tick += 1

    def all_off(self) -> None:
        self.outputs = list(self._off)
        with contextlib.suppress(Exception):
            self.driver.write(self.outputs)


def _try_realtime() -> dict[str, bool]:
    """SCHED_FIFO and mlockall where permitted; quietly carry on where not."""
    got = {"sched_fifo": False, "mlock": False}
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
        got["sched_fifo"] = True
    except (OSError, AttributeError):
        pass
    try:
        # MCL_CURRENT only: with MCL_FUTURE every later mapping (a thread's
        # stack, numpy's buffers) is faulted in whole, which stalls the first
        # ticks past the watchdog.
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        got["mlock"] = libc.mlockall(1) == 0
    except OSError:
        pass
    return got


def _die_with_parent() -> None:
    with contextlib.suppress(OSError, AttributeError):
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG


def loop_main(
    cfg: LoopConfig, cmd_conn: Connection, events: EventSink, ring_name: str, ring_capacity: int
) -> None:
    """The loop process. Returns (and leaves every output off) on Shutdown, on
    the backend's death, or on any error, which it reports first."""
    _die_with_parent()
    stop = {"flag": False}
    signal.signal(signal.SIGTERM, lambda *_: stop.update(flag=True))
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    ring = TelemetryRing.attach(ring_name, cfg.rig.n_wires, ring_capacity)
    driver = make_driver(cfg)
    loop = Loop(cfg, driver, ring, events)
    loop.tripped = cfg.start_tripped
    try:
        rt = _try_realtime() if cfg.realtime else {"sched_fifo": False, "mlock": False}
        loop.emit(
            "loop_ready", None, rate_hz=cfg.rate_hz, sim_speed=cfg.sim_speed, tripped=cfg.start_tripped, **rt
        )
        time.sleep(0.05)  # let the event queue's feeder thread start before the clock does
        gc.collect()
        gc.freeze()  # what exists now is never scanned again: no long collections mid-run
        try:
            driver.open()  # the board's watchdog runs from here: kick within watchdog_ms
        except Exception as exc:  # no board, wrong firmware, no permission: say so and stop
            loop.emit("driver_failed", None, message=f"{type(exc).__name__}: {exc}")
            return
        loop.all_off()
        loop.emit("driver_open", None, driver=driver.name)
        ticks_per_wake = max(1, math.floor(cfg.sim_speed))
        wake_s = cfg.tick_s * ticks_per_wake / cfg.sim_speed
        spin_s = min(0.0003, wake_s / 4)
        t0 = time.perf_counter()
        next_stats = time.monotonic()
        wake = 0
        while not stop["flag"]:
            deadline = t0 + wake * wake_s
            now = wait_until(deadline, spin_s)
            late_us = (now - deadline) * 1e6
            loop.lateness.add(late_us)
            if late_us > cfg.watchdog_ms * 1000.0 and loop.tripped is None:
                loop.trip(f"loop stalled: a tick was {late_us / 1000:.0f} ms late")
            wall = time.time()
            for i in range(ticks_per_wake):
                commands: list[m.Command] = []
                while cmd_conn.poll():
                    commands.append(cmd_conn.recv())
                if any(isinstance(c, m.Shutdown) for c in commands):
                    stop["flag"] = True
                loop.step(commands, late_us if i == 0 else 0.0, wall)
            wake += 1
            if late_us > 10 * wake_s * 1e6:
                # Far behind (a stall): re-anchor instead of racing to catch up.
                t0 = time.perf_counter() - wake * wake_s
            if cfg.parent_pid is not None and os.getppid() != cfg.parent_pid:
                break
            if time.monotonic() >= next_stats:
                next_stats += cfg.stats_every_s
                loop.emit("stats", None, **loop.lateness.snapshot())
    except (EOFError, BrokenPipeError):
        pass  # the backend went away: fall through to outputs off
    except Exception:
        loop.all_off()
        with contextlib.suppress(Exception):
            loop.emit("loop_error", traceback=traceback.format_exc(limit=8))
    finally:
        loop.all_off()
        with contextlib.suppress(Exception):
            loop.end_run("incomplete", "the loop stopped")
        with contextlib.suppress(Exception):
            driver.close()
        ring.close()
