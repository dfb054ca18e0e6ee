"""The loop process: its entry (`loop_main`), its wake loop and its OS setup.

Runs in its own OS process (the GIL of a busy web server would make a thread
late by milliseconds); paced by sleep-then-spin against absolute deadlines,
each wake one or more ticks of `backend.loop.tick.Loop`; SCHED_FIFO and
locked memory where the OS permits.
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
from multiprocessing.connection import Connection

from smalab.backend.loop import messages as m
from smalab.backend.loop.channel import EventChannel
from smalab.backend.loop.config import LoopConfig, make_driver
from smalab.backend.loop.ring import TelemetryRing
from smalab.backend.loop.tick import Loop
from smalab.backend.loop.timing import Pacer, SimClock, wait_until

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
