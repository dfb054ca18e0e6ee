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
from typing import Any, Protocol, assert_never

import numpy as np
from numpy.typing import NDArray

from smalab.backend.control.controllers import PlantKnowledge
from smalab.backend.control.model import ModelGains
from smalab.backend.control.paper import PaperGains
from smalab.backend.control.program import PreheatTimeout, RunProgram
from smalab.backend.control.schedule import lay_windows, period_ticks
from smalab.backend.loop import joint_guard
from smalab.backend.loop import messages as m
from smalab.backend.loop.channel import EventChannel
from smalab.backend.loop.ring import PREHEATING, RUNNING, TRIPPED, TelemetryRing
from smalab.backend.loop.safety import SafetyLimits, SafetyMonitor
from smalab.backend.loop.timing import Lateness, Pacer, SimClock, wait_until
from smalab.hardware import registry
from smalab.hardware.driver import Driver
from smalab.hardware.registry import DriverSetup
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
    channels: tuple[int, ...] = ()  # each wire's channel (empty: 0, 1, ...)
    driver_options: dict[str, Any] = field(default_factory=dict)  # a lab's own driver's [driver_options]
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
    """The rig's driver by its entry-point name (smalab.hardware.registry), built, not opened."""
    builtin_config = {"sim": cfg.rig, "serial": cfg.serial, "s626": cfg.s626}.get(cfg.driver)
    setup = DriverSetup(
        name=cfg.driver,
        channels=cfg.channels or tuple(range(cfg.rig.n_wires)),
        tick_s=cfg.tick_s,
        watchdog_ms=cfg.watchdog_ms,
        supply_current_A=cfg.rig.current_A,
        seed=cfg.seed,
        options=cfg.driver_options,
        config=builtin_config,
    )
    return registry.make(setup)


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
        self._pending_ids: list[int] = []  # the backend's accepted changes the pending gains carry
        self._pending_wire: dict[int, tuple[PaperGains, ModelGains, list[int]]] = {}  # one wire's, in a run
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
        self._pairs = joint_guard.rig_pairs(cfg.rig)  # never both wires of a pair (joint_guard.py)
        self._rule = joint_guard.initial(self._pairs)
        self._T_last: tuple[float, ...] = ()  # the last tick's readings (a run's start: its guard)

    # -- events --------------------------------------------------------
    def stamp(self) -> tuple[int, float, float]:
        """(tick, rig time s, wall s): the first fields of every event."""
        return self.tick, self.tick * self.cfg.tick_s, time.time()

    def emit(self, event: m.Event) -> None:
        self.events.put(event)

    # -- commands ------------------------------------------------------
    def handle(self, cmd: m.Command) -> None:
        match cmd:
            case m.EStop():
                self.trip(f"emergency stop ({cmd.source})", estop=True)
            case m.Trip():
                self.trip(cmd.reason)
            case m.Reset():
                self.reset()
            case m.StartRun():
                self.start_run(cmd)
            case m.StopRun():
                if self.run_id == cmd.run_id:
                    self.end_run("stopped", "stopped by the operator")
            case m.SetGains() if cmd.wire is not None:
                ids = self._pending_wire.get(cmd.wire, (cmd.paper, cmd.model, []))[2]
                if cmd.request_id:
                    ids = [*ids, cmd.request_id]
                self._pending_wire[cmd.wire] = (cmd.paper, cmd.model, ids)
                if self.program is None:
                    self._apply_gains()
            case m.SetGains():
                self._pending_gains = (cmd.paper, cmd.model)
                if cmd.request_id:
                    self._pending_ids.append(cmd.request_id)
                if self.program is None:
                    self._apply_gains()
            case m.Stall():
                if self.cfg.allow_test_commands:
                    time.sleep(cmd.ms / 1000.0)
                else:
                    self.emit(m.Refused(*self.stamp(), run_id=None, reason="test commands are disabled"))
            case m.Shutdown():
                pass  # loop_main stops after this tick
            case _:
                assert_never(cmd)

    def _apply_gains(self) -> None:
        """At a period boundary: the pending change for every wire, then any one wire's own."""
        if self._pending_gains is not None:
            self.paper_gains, self.model_gains = self._pending_gains
            ids, self._pending_gains, self._pending_ids = tuple(self._pending_ids), None, []
            if self.program is not None:
                self.program.set_gains(self.paper_gains, self.model_gains)
            self.emit(
                m.GainsApplied(
                    *self.stamp(),
                    run_id=self.run_id,
                    paper=asdict(self.paper_gains),
                    model=asdict(self.model_gains),
                    request_ids=ids,
                )
            )
        for w, (paper, model, wire_ids) in sorted(self._pending_wire.items()):
            if self.program is not None and 0 <= w < self.n:  # between runs there is no wire's program
                self.program.set_wire_gains(w, paper, model)
            self.emit(m.GainsApplied(*self.stamp(), run_id=self.run_id, paper=asdict(paper),
                                     model=asdict(model), request_ids=tuple(wire_ids), wire=w))  # fmt: skip
        self._pending_wire.clear()

    def start_run(self, cmd: m.StartRun) -> None:
        refused = None
        if self.tripped is not None:
            refused = f"tripped: {self.tripped}; reset first"
        elif self.run_id is not None:
            refused = f"run {self.run_id} is running"
        elif len(cmd.refs) != self.n:
            refused = f"{len(cmd.refs)} trajectories for {self.n} wires"
        elif all(r is None for r in cmd.refs):
            refused = "every wire is held off"
        elif missing := cmd.unplanned():
            refused = f"wire {missing[0]}'s heating plan is missing (the server makes it before the start)"
        if refused is not None:
            self.emit(m.Refused(*self.stamp(), run_id=cmd.run_id, reason=refused))
            return
        reset_rig = getattr(self.driver, "reset_rig", None)
        if cmd.seed is not None and callable(reset_rig):
            reset_rig(cmd.seed)
            self._T_last = ()  # the fresh rig's wires are cold: none left hot for the guard
            # A fresh simulated rig, not a jump of the same wire's temperature.
            self.safety = SafetyMonitor(self.cfg.limits, self.n, self.cfg.tick_s)
        self.paper_gains, self.model_gains = cmd.paper_gains, cmd.model_gains
        if self._pending_gains is not None:  # a change sent before the run: carried into it
            self.paper_gains, self.model_gains = self._pending_gains
        plant = (
            cmd.plant if cmd.plant is not None else PlantKnowledge.for_rig(self.cfg.rig, self.cfg.period_ms)
        )
        self.program = RunProgram(
            cmd.refs,
            plant,
            cmd.options,
            cmd.paper_gains,
            cmd.model_gains,
            controllers=cmd.controllers,
            wire_gains=cmd.wire_gains,
            plans=cmd.plans,
        )
        self.run_id = cmd.run_id
        self._run_tick0 = self.tick
        self._pairs = cmd.pairs or joint_guard.rig_pairs(self.cfg.rig)
        self._rule = joint_guard.initial(self._pairs, self._T_last)  # a wire left hot stays active
        self.emit(m.RunStarted(*self.stamp(), run_id=cmd.run_id, seed=cmd.seed))

    def end_run(self, state: str, reason: str | None = None) -> None:
        if self.run_id is None:
            return
        self.emit(m.RunEnded(*self.stamp(), run_id=self.run_id, state=state, reason=reason))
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
            self.emit(m.Tripped(*self.stamp(), run_id=self.run_id, reason=reason, estop=estop))
        self.end_run("tripped", reason)

    def reset(self) -> None:
        if self.tripped is None:
            self.emit(m.ResetDone(*self.stamp(), note="nothing to reset"))
            return
        reading = self.driver.read()
        hot = [T for T in reading.T_C if T > self.cfg.limits.max_temperature_C]
        if hot:
            reason = f"still above the limit ({max(hot):.1f} °C); wait for it to cool"
            self.emit(m.Refused(*self.stamp(), run_id=None, reason=reason))
            return
        self.driver.reset_watchdog()
        self.tripped = None
        self.safety = SafetyMonitor(self.cfg.limits, self.n, self.cfg.tick_s)
        self.emit(m.ResetDone(*self.stamp()))

    # -- the tick ------------------------------------------------------
    def step(self, commands: list[m.Command], lateness_us: float, wall_s: float) -> None:
        for cmd in commands:
            self.handle(cmd)
        reading = self.driver.read()
        self._T_last = reading.T_C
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
                        assert self.run_id is not None
                        start_s = self.program.start_s
                        self.emit(m.PreheatDone(*self.stamp(), run_id=self.run_id, start_s=start_s))
                    if self._pairs:
                        g = joint_guard.guard(self._pairs, self._rule, widths, reading.T_C)
                        widths, self._rule = g.widths_ms, g.states
                    self._widths = widths
                    self._pattern = lay_windows(widths, self.per, self.cfg.tick_s * 1000.0)
                    t = self.program.t_traj_s - self.program.period_s
                    self._T_ref = [
                        r.reference_scalar(max(t, 0.0)) if r is not None and len(r.T_C) else math.nan
                        for r in self.program.refs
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
                *joint_guard.ring_joints(reading.joint_counts, len(self.cfg.rig.joints)),
            )
        )
        self.tick += 1

    def all_off(self) -> None:
        self.outputs = list(self._off)
        with contextlib.suppress(Exception):
            self.driver.write(self.outputs)


FIFO_PRIORITY = 10  # SCHED_FIFO priority: needs CAP_SYS_NICE or an rtprio limit >= this (docs/realtime.md)


def _try_realtime(fifo: bool = True) -> dict[str, bool]:
    """SCHED_FIFO (when `fifo`) and mlockall where permitted; quietly carry on where not."""
    got = {"sched_fifo": False, "mlock": False}
    if fifo:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(FIFO_PRIORITY))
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


def wants_fifo(cfg: LoopConfig) -> bool:
    """SCHED_FIFO for real drivers and the sim at real time or slower. A dry run
    faster than real time computes most of each wake: at FIFO priority that is
    CPU the kernel counts against every real-time task (95 % of each second,
    `sched_rt_runtime_us`), and once over it all of them, other servers' loops
    too, stop for the rest of the second (about 50 ms). Its clock slows instead."""
    return cfg.driver != "sim" or cfg.sim_speed <= 1.0


class _GcPause:
    """A gc callback: the longest collection so far, µs."""

    def __init__(self) -> None:
        self.max_us = 0.0
        self._t = 0.0

    def __call__(self, phase: str, info: dict[str, int]) -> None:
        if phase == "start":
            self._t = time.perf_counter()
        else:
            self.max_us = max(self.max_us, (time.perf_counter() - self._t) * 1e6)


def _flush_events(events: EventChannel, timeout_s: float) -> None:
    """Before the process ends: the outbox into the pipe (a run's end must arrive)."""
    end = time.monotonic() + timeout_s
    while events.flush() and time.monotonic() < end:
        time.sleep(0.002)


def loop_main(
    cfg: LoopConfig, cmd_conn: Connection, events: EventChannel, ring_name: str, ring_capacity: int
) -> None:
    """The loop process. Returns (and leaves every output off) on Shutdown, on
    the backend's death, or on any error, which it reports first.

    One thread, no helpers: events go out through `events` on this thread
    (no feeder thread to share the GIL with) and commands are polled once a
    wake. Its stats say how long its garbage collections took."""
    _die_with_parent()
    stop = {"flag": False}
    signal.signal(signal.SIGTERM, lambda *_: stop.update(flag=True))
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    ring = TelemetryRing.attach(ring_name, cfg.rig.n_wires, ring_capacity, len(cfg.rig.joints))
    driver = make_driver(cfg)
    loop = Loop(cfg, driver, ring, events)
    loop.tripped = cfg.start_tripped
    sim = cfg.driver == "sim"
    try:
        rt = _try_realtime(wants_fifo(cfg)) if cfg.realtime else {"sched_fifo": False, "mlock": False}
        loop.emit(
            m.LoopReady(
                *loop.stamp(),
                rate_hz=cfg.rate_hz,
                sim_speed=cfg.sim_speed,
                tripped=cfg.start_tripped,
                sched_fifo=rt["sched_fifo"],
                mlock=rt["mlock"],
            )
        )
        gc.collect()
        gc.freeze()  # what exists now is never scanned again: collections stay short
        gc_pause = _GcPause()
        gc.callbacks.append(gc_pause)
        try:
            driver.open()  # the board's watchdog runs from here: kick within watchdog_ms
        except Exception as exc:  # no board, wrong firmware, no permission: say so and stop
            loop.emit(m.DriverFailed(*loop.stamp(), message=f"{type(exc).__name__}: {exc}"))
            return
        loop.all_off()
        loop.emit(m.DriverOpen(*loop.stamp(), driver=driver.name))
        ticks_per_wake = max(1, math.floor(cfg.sim_speed))
        wake_s = cfg.tick_s * ticks_per_wake / cfg.sim_speed
        spin_s = min(0.0003, wake_s / 4)
        pacer = Pacer(wake_s, cfg.watchdog_ms / 1000.0, slows=sim, t0=time.perf_counter())
        clock = SimClock(cfg.sim_speed, cfg.tick_s) if sim else None
        next_stats = time.monotonic()
        while not stop["flag"]:
            now = wait_until(pacer.deadline(), spin_s)
            late_s, trips = pacer.woke(now)
            late_us = late_s * 1e6
            loop.lateness.add(late_us)
            if trips and loop.tripped is None:
                loop.trip(f"loop stalled: a tick was {late_us / 1000:.0f} ms late")
            wall = time.time()
            commands: list[m.Command] = []
            while cmd_conn.poll():
                commands.append(cmd_conn.recv())
            if any(isinstance(c, m.Shutdown) for c in commands):
                stop["flag"] = True
            for i in range(ticks_per_wake):
                loop.step(commands if i == 0 else [], late_us if i == 0 else 0.0, wall)
            events.flush()
            if cfg.parent_pid is not None and os.getppid() != cfg.parent_pid:
                break
            if time.monotonic() >= next_stats:
                next_stats += cfg.stats_every_s
                snap = {k: float(v) for k, v in loop.lateness.snapshot().items()}
                actual = clock.sample(loop.tick, time.perf_counter()) if clock is not None else None
                loop.emit(
                    m.Stats(
                        *loop.stamp(),
                        lateness=snap,
                        events_dropped=events.dropped,
                        gc_max_us=gc_pause.max_us,
                        sim_speed_actual=actual,
                        sim_slowed_s=pacer.slowed_s if clock is not None else 0.0,
                    )
                )
    except (EOFError, BrokenPipeError):
        pass  # the backend went away: fall through to outputs off
    except Exception:
        loop.all_off()
        with contextlib.suppress(Exception):
            loop.emit(m.LoopError(*loop.stamp(), traceback=traceback.format_exc(limit=8)))
    finally:
        loop.all_off()
        with contextlib.suppress(Exception):
            loop.end_run("incomplete", "the loop stopped")
        with contextlib.suppress(Exception):
            driver.close()
        with contextlib.suppress(Exception):
            _flush_events(events, 2.0)
        ring.close()
