"""The loop's tick: `Loop`, which owns the driver, the safety monitor and the active run.

Each tick it reads the driver, checks safety, sets the PWM outputs and records,
after the commands that came since the last. `Loop.step()` needs no clock beyond
the one passed in, so tests drive it directly; `backend.loop.process.loop_main`
paces it in the loop process.
"""

from __future__ import annotations

import contextlib
import math
import time
from dataclasses import asdict
from typing import Protocol, assert_never

import numpy as np
from numpy.typing import NDArray

from smalab.backend.control.model import ModelGains
from smalab.backend.control.paper import PaperGains
from smalab.backend.control.program import PreheatTimeout, RunProgram
from smalab.backend.control.schedule import lay_windows, period_ticks
from smalab.backend.loop import joint_guard
from smalab.backend.loop import messages as m
from smalab.backend.loop.config import LoopConfig
from smalab.backend.loop.ring import PREHEATING, RUNNING, TRIPPED, TelemetryRing
from smalab.backend.loop.run_start import refusal, run_program
from smalab.backend.loop.safety import SafetyMonitor
from smalab.backend.loop.timing import Lateness
from smalab.hardware.driver import Driver


class EventSink(Protocol):
    def put(self, event: m.Event) -> None: ...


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
        refused = refusal(cmd, self.tripped, self.run_id, self.n)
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
        self.program = run_program(cmd, self.cfg)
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
