"""The loop's parts without a process or a clock: safety, the ring, lateness,
the sim driver, and Loop.step driven tick by tick."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from smalab.backend.control.model import ModelGains
from smalab.backend.control.paper import PaperGains
from smalab.backend.control.program import ProgramOptions
from smalab.backend.headless import RunSetup, run
from smalab.backend.loop import messages as m
from smalab.backend.loop.config import LoopConfig, make_driver
from smalab.backend.loop.ring import TelemetryRing
from smalab.backend.loop.safety import SafetyLimits, SafetyMonitor
from smalab.backend.loop.tick import Loop
from smalab.backend.loop.timing import Lateness
from smalab.backend.trajectories import RigLimits, parse_json, sample
from smalab.hardware.driver import Fault, Reading
from smalab.hardware.sim_driver import SimDriver
from smalab.sim.params import RigParams

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def reading(T: float, conv: int, faults: frozenset[Fault] = frozenset()) -> Reading:
    return Reading(T_C=(T,), conversion=conv, faults=faults)


class TestSafety:
    def mon(self, **kw: float) -> SafetyMonitor:
        return SafetyMonitor(SafetyLimits(**kw), 1, 0.002)

    def test_quiet_when_all_is_well(self) -> None:
        s = self.mon()
        for k in range(2000):
            assert s.check(k, reading(40 + 0.01 * (k % 7), k // 10), [k % 2 == 0]) is None

    def test_temperature_limit(self) -> None:
        assert "above the limit 90" in (self.mon().check(0, reading(90.5, 0), [False]) or "")

    @pytest.mark.parametrize(("T", "word"), [(400.0, "open"), (math.nan, "open"), (-60.0, "short")])
    def test_open_and_short(self, T: float, word: str) -> None:
        assert word in (self.mon().check(0, reading(T, 0), [False]) or "")

    def test_implausible_rate(self) -> None:
        s = self.mon()
        assert s.check(0, reading(40.0, 0), [False]) is None  # held from before: no baseline
        assert s.check(10, reading(40.0, 1), [False]) is None
        assert "°C/s" in (s.check(20, reading(42.0, 2), [False]) or "")  # 2 °C in 20 ms = 100 °C/s

    def test_the_reading_held_at_a_reset_is_no_rate_baseline(self) -> None:
        """A board frozen mid-run and resumed: the sample held from before the freeze, then
        the wire as it cooled meanwhile; the monitor made at the reset must not see a rate."""
        s = self.mon()
        assert s.check(4000, reading(26.0, 100), [False]) is None  # the held, pre-freeze sample
        assert s.check(4003, reading(23.9, 101), [False]) is None  # 2.1 °C "in 6 ms": not a rate
        assert s.check(4013, reading(23.9, 102), [False]) is None
        assert "°C/s" in (s.check(4023, reading(26.0, 103), [False]) or "")

    def test_stuck_only_while_heated(self) -> None:
        s = self.mon(stuck_s=1.0)
        for k in range(600):  # unheated and constant: fine
            assert s.check(k, reading(30.0, k // 10), [False]) is None
        reason = None
        for k in range(600, 1200):
            reason = reason or s.check(k, reading(30.0, k // 10), [True if k % 2 else False])
        assert reason is not None and "stuck" in reason

    def test_duty_limit_over_the_window(self) -> None:
        s = self.mon(duty_limit=0.5, duty_window_s=0.2)
        reason = None
        for k in range(200):
            reason = reason or s.check(k, reading(40.0 + 0.01 * (k % 3), k // 10), [k % 4 != 0])
        assert reason is not None and "duty 0.7" in reason

    def test_driver_faults(self) -> None:
        assert "watchdog" in (
            self.mon().check(0, reading(30.0, 0, frozenset({Fault.WATCHDOG})), [False]) or ""
        )


def test_ring_single_writer_many_readers() -> None:
    ring = TelemetryRing.create(2, capacity=64)
    try:
        reader = TelemetryRing.attach(ring.name, 2, 64)
        row = (
            0,
            0.0,
            0.0,
            0,
            math.nan,
            0,
            0.0,
            (1.0, 2.0),
            (1.0, 2.0),
            (math.nan,) * 2,
            (0.0, 0.0),
            (0, 1),
            (5, 6),
        )
        for k in range(10):
            ring.write((k, *row[1:]))
        rows, pos, lost = reader.read_since(0)
        assert rows["tick"].tolist() == list(range(10)) and pos == 10 and lost == 0
        for k in range(10, 200):  # overrun the reader
            ring.write((k, *row[1:]))
        rows, pos, lost = reader.read_since(pos)
        assert lost > 0 and rows["tick"][-1] == 199 and len(rows) + lost == 190
        assert rows["encoder_counts"][0].tolist() == [5, 6]
        reader.close()
    finally:
        ring.close()


def test_lateness_percentiles() -> None:
    lat = Lateness(late_threshold_us=1000.0)
    for v in [10.0] * 990 + [2000.0] * 10:
        lat.add(v)
    snap = lat.snapshot()
    assert snap["ticks"] == 1000 and snap["late_ticks"] == 10
    assert 10 <= snap["p50"] <= 12.6 and snap["p999"] == 2000.0 and snap["max"] == 2000.0


def test_sim_driver_watchdog_latches_until_reset() -> None:
    now = [0.0]
    d = SimDriver(RigParams(), clock=lambda: now[0])
    d.open()
    for _ in range(10):
        now[0] += 0.002
        d.write([True])
        d.kick()
    assert Fault.WATCHDOG not in d.read().faults
    now[0] += 0.060  # 60 ms without a kick
    d.kick()
    assert Fault.WATCHDOG in d.read().faults
    d.write([True])  # forced off while latched
    assert not d._pending[-1][0]
    d.reset_watchdog()
    assert Fault.WATCHDOG not in d.read().faults


def test_sim_driver_reading_holds_between_conversions() -> None:
    d = SimDriver(RigParams())
    d.open()
    seen = []
    for _ in range(40):
        d.write([True])
        seen.append(d.read().conversion)
    assert seen[:9] == [0] * 9 and seen[9] == 1 and seen[19] == 2


class _Events:
    def __init__(self) -> None:
        self.items: list[m.Event] = []

    def put(self, ev: m.Event) -> None:
        self.items.append(ev)


def _loop(rig: RigParams | None = None) -> tuple[Loop, TelemetryRing, _Events]:
    cfg = LoopConfig(rig=rig or RigParams())
    ring = TelemetryRing.create(1, 1 << 18)
    ev = _Events()
    loop = Loop(cfg, make_driver(cfg), ring, ev)
    loop.driver.open()
    return loop, ring, ev


@pytest.mark.parametrize("rate_hz", [500.0, 2000.0])
def test_loop_step_reproduces_the_headless_run_exactly(rate_hz: float) -> None:
    spec = {"kind": "steps", "steps": [{"T_C": 35, "hold_s": 30}, {"T_C": 38, "hold_s": 20}]}
    ref = sample(parse_json(spec), RigLimits())
    rig = RigParams(tick_s=1.0 / rate_hz)
    loop, ring, ev = _loop(rig)
    try:
        loop.handle(m.StartRun(1, (ref,), ProgramOptions(), PaperGains(), ModelGains(), seed=4))
        while loop.program is not None:
            loop.step([], 0.0, 0.0)
        rows, _, _ = ring.read_since(0)
        rows = rows[rows["run_id"] == 1]
        headless = run([ref], RunSetup(rig=rig, seed=4)).table
        assert len(rows) == len(headless.t_s)
        np.testing.assert_array_equal(rows["switch"], headless.switch)
        np.testing.assert_allclose(rows["T_meas_C"], headless.T_meas_C, atol=1e-9)
        assert [e.kind for e in ev.items][-1] == "run_ended"
        last = ev.items[-1]
        assert isinstance(last, m.RunEnded) and last.state == "complete"
    finally:
        ring.close()


def test_loop_estop_is_off_in_the_same_tick_and_latched() -> None:
    ref = sample(parse_json(json.loads((EXAMPLES / "steps_paper.json").read_text())), RigLimits())
    loop, ring, ev = _loop()
    try:
        loop.handle(m.StartRun(1, (ref,), ProgramOptions(), PaperGains(), ModelGains(), seed=0))
        for _ in range(3):
            loop.step([], 0.0, 0.0)
        assert loop.outputs == [True]  # heating at the start of the first step
        loop.step([m.EStop("test")], 0.0, 0.0)
        assert loop.outputs == [False] and loop.tripped is not None
        rows, _, _ = ring.read_since(0)
        assert rows["switch"][-1][0] == 0
        loop.step([m.StartRun(2, (ref,), ProgramOptions(), PaperGains(), ModelGains(), 0)], 0.0, 0.0)
        assert loop.run_id is None and ev.items[-1].kind == "refused"
        loop.step([m.Reset()], 0.0, 0.0)
        assert loop.tripped is None
    finally:
        ring.close()


def test_loop_applies_gains_at_the_next_period() -> None:
    ref = sample(parse_json(json.loads((EXAMPLES / "steps_paper.json").read_text())), RigLimits())
    loop, ring, ev = _loop()
    try:
        loop.handle(m.StartRun(1, (ref,), ProgramOptions(), PaperGains(), ModelGains(), seed=0))
        for _ in range(30):
            loop.step([], 0.0, 0.0)
        loop.step([m.SetGains(PaperGains(kp=70.0), ModelGains())], 0.0, 0.0)
        assert loop.paper_gains.kp == 55.0  # not yet: mid-period
        while loop.tick < 100:
            loop.step([], 0.0, 0.0)
        loop.step([], 0.0, 0.0)  # tick 100: the next period
        applied = [e for e in ev.items if e.kind == "gains_applied"]
        assert applied and applied[0].tick == 100 and loop.paper_gains.kp == 70.0
    finally:
        ring.close()
