"""The loop's pacing (a stall trips a real driver's loop, slows the sim's clock),
its event channel (never blocks the loop, never drops a run's events), and the
loop process itself with the sim driver."""

from __future__ import annotations

import multiprocessing as mp
import time

from smalab.backend.loop import messages as m
from smalab.backend.loop.channel import DROPPABLE, OUTBOX_BYTES, EventChannel
from smalab.backend.loop.config import LoopConfig
from smalab.backend.loop.process import loop_main, wants_fifo
from smalab.backend.loop.ring import TelemetryRing
from smalab.backend.loop.timing import Pacer, SimClock, sim_clock_health
from smalab.hardware.driver import Fault
from smalab.hardware.sim_driver import SimDriver
from smalab.sim.params import RigParams


def test_a_real_drivers_pacer_trips_on_a_stall_and_re_anchors() -> None:
    p = Pacer(wake_s=0.002, trip_s=0.050, slows=False, t0=0.0)
    assert p.woke(0.0001) == (0.0001, False)
    late, trips = p.woke(0.002 + 0.060)  # 60 ms late
    assert trips and abs(late - 0.060) < 1e-9
    assert abs(p.deadline() - (0.062 + 0.002)) < 1e-9  # a wake from now, not a race to catch up
    assert p.slowed_s == 0.0


def test_the_sims_pacer_never_trips_its_clock_slows_instead() -> None:
    p = Pacer(wake_s=0.002, trip_s=0.050, slows=True, t0=0.0)
    now = 0.0
    for _ in range(100):
        now = p.deadline() + 0.003  # every wake 3 ms late: the loop cannot keep up
        assert p.woke(now)[1] is False
    _, trips = p.woke(p.deadline() + 0.200)  # and one 200 ms stall
    assert not trips
    assert p.slowed_s >= 0.200
    clock = SimClock(asked_x=40.0, tick_s=0.002)
    assert clock.sample(0, 10.0) is None
    assert clock.sample(2000, 12.0) == 2.0  # 4 s of rig time in 2 s of wall time


def test_sim_clock_health_says_how_far_below_the_asked_speed() -> None:
    h = sim_clock_health(40.0, {"sim_speed_actual": 31.0, "sim_slowed_s": 1.5})
    assert h["ratio"] == 31.0 / 40.0 and h["slowed_s"] == 1.5
    assert h["note"] == "running at 31x of the asked 40x: the loop cannot keep up"
    assert sim_clock_health(40.0, {"sim_speed_actual": 39.9})["note"] is None
    assert sim_clock_health(40.0, {})["actual_x"] is None


def test_fifo_only_where_it_costs_no_one_else() -> None:
    assert wants_fifo(LoopConfig(driver="serial"))
    assert wants_fifo(LoopConfig(driver="sim", sim_speed=1.0))
    assert not wants_fifo(LoopConfig(driver="sim", sim_speed=20.0))


def test_the_sim_drivers_watchdog_runs_on_the_simulated_clock() -> None:
    d = SimDriver(RigParams())
    d.open()
    d.write([True])
    d.kick()
    time.sleep(0.08)  # 80 ms of wall time between two ticks: the simulated rig did not wait
    d.write([True])
    d.kick()
    assert Fault.WATCHDOG not in d.read().faults


def ev(kind: str, i: int, size: int = 0) -> m.Event:
    """A stats event padded to about `size` bytes pickled, or a run's end."""
    if kind == "run_ended":
        return m.RunEnded(i, i * 0.002, 0.0, run_id=1, state="complete", reason=None)
    return m.Stats(i, i * 0.002, 0.0, lateness={f"pad{k}": float(k) for k in range(size // 20)})


def test_the_channel_never_blocks_and_keeps_a_runs_events_when_nobody_reads() -> None:
    ch = EventChannel(mp.get_context("spawn"))
    try:
        t0 = time.perf_counter()
        for i in range(3000):  # ~3 MB: far past the pipe's 64 KiB, nobody draining
            ch.put(ev("stats", i, 1000))
        ch.put(ev("run_ended", 3000))
        elapsed = time.perf_counter() - t0
        assert elapsed < 10.0  # a blocking write would never return
        assert ch.pending() >= OUTBOX_BYTES - 2000  # what the pipe refused waits in the outbox
        assert ch.dropped > 0 and "stats" in DROPPABLE  # routine events over the bound: counted
        got: list[m.Event] = []
        end = time.monotonic() + 30
        while (ch.pending() or not got or got[-1].kind != "run_ended") and time.monotonic() < end:
            ch.flush()
            got += ch.drain()
        kinds = [e.kind for e in got]
        assert kinds[-1] == "run_ended"  # never dropped, in order, last
        assert len(kinds) == 3001 - ch.dropped
        ticks = [e.tick for e in got]
        assert ticks == sorted(ticks)
    finally:
        ch.close()


def test_the_loop_process_slows_the_sim_clock_on_a_stall_and_reports_it() -> None:
    ctx = mp.get_context("spawn")
    cfg = LoopConfig(realtime=False, allow_test_commands=True, stats_every_s=0.1)
    ring = TelemetryRing.create(cfg.rig.n_wires, 1 << 12)
    events = EventChannel(ctx)
    parent, child = ctx.Pipe()
    proc = ctx.Process(target=loop_main, args=(cfg, child, events, ring.name, 1 << 12), daemon=True)
    proc.start()
    child.close()
    got: list[m.Event] = []

    def wait_for(pred: object, timeout_s: float = 60.0) -> m.Event:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            got.extend(events.drain())
            for e in got:
                if callable(pred) and pred(e):
                    return e
            time.sleep(0.02)
        raise TimeoutError([e.kind for e in got][-20:])

    try:
        wait_for(lambda e: e.kind == "driver_open")
        parent.send(m.Stall(120.0))
        stats = wait_for(lambda e: isinstance(e, m.Stats) and e.sim_slowed_s >= 0.1)
        assert isinstance(stats, m.Stats)
        assert stats.lateness["max"] >= 100_000  # the stall is in the lateness, µs
        assert stats.events_dropped == 0
        assert not [e for e in got if e.kind == "tripped"]
        parent.send(m.Shutdown())
        proc.join(30)
        assert proc.exitcode == 0
    finally:
        if proc.is_alive():
            proc.kill()
        events.close()
        ring.close()
