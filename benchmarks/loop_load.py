"""The loop's timing under load, and telemetry latency.

    python -m benchmarks.loop_load [--seconds 60] [--readers 10] [--silent 0] [--rps 50]
                                   [--browser] [--second-server] [--sim-speed 1]

Starts `smalab serve` (simulated rig, real time by default: 500 Hz), runs a
long trajectory, and for `--seconds` keeps the load going: `--readers`
WebSocket clients reading telemetry (in a few client processes, so the
clients' own GIL is not what is measured), `--silent` WebSocket clients that
never read, `--rps` REST requests a second, and optionally a headless
chromium showing the panel with its 3D view (`--browser`) and a second server
at 20x running its own run (`--second-server`), as in issue 10.

Every tick's lateness comes with the telemetry, so the percentiles are over
exactly the loaded window; a trip (the loop stalled) is counted, reset and the
run started again. Telemetry latency is, per sample, the client's receive time
minus the loop's wall clock at that tick (same machine, same clock). The loop
process's threads, page faults and context switches are read from /proc.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import multiprocessing as mp
import os
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import numpy as np
from websockets.sync.client import connect

from benchmarks.machine import describe
from tests.server import Server, SilentSocket


def ws_reader(url: str, seconds: float, keep_lateness: bool, out: Any) -> None:
    """One reader (a client process's thread): every sample's latency; reader 0 keeps every tick."""
    lat: list[float] = []
    late: list[float] = []
    ticks: list[int] = []
    trips = 0
    closed: str | None = None
    end = time.monotonic() + seconds
    with connect(url, max_size=2**26, open_timeout=30) as ws:
        while time.monotonic() < end:
            try:
                text = ws.recv(timeout=1.0)
            except TimeoutError:
                continue
            except Exception as exc:  # closed by the server
                closed = f"{type(exc).__name__}: {exc}"
                break
            now = time.time()
            msg = json.loads(text)
            if msg["type"] == "safety_event" and msg["kind"] == "tripped":
                trips += 1
            if msg["type"] != "telemetry":
                continue
            lat.extend(now - w for w in msg["wall_s"])
            if keep_lateness:
                late.extend(msg["lateness_us"])
                ticks.extend(msg["tick"])
    out.put({"latency_s": lat, "lateness_us": late, "ticks": ticks, "trips": trips, "closed": closed})


def _reader_process(url: str, seconds: float, n: int, first: bool, out: Any) -> None:
    threads = [
        threading.Thread(target=ws_reader, args=(url, seconds, first and i == 0, out)) for i in range(n)
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join()


def rest_load(url: str, rps: float, stop: threading.Event, counts: dict[str, int]) -> None:
    paths = ["/api/health", "/api/runs", "/api/gains", "/api/trajectories"]
    with httpx.Client(base_url=url, timeout=10) as http:
        k = 0
        t0 = time.perf_counter()
        while not stop.is_set():
            try:
                r = http.get(paths[k % len(paths)])
                key = str(r.status_code)
            except httpx.HTTPError as exc:
                key = type(exc).__name__
            counts[key] = counts.get(key, 0) + 1
            k += 1
            time.sleep(max(0.0, t0 + k / rps - time.perf_counter()))


def browser_load(url: str, stop: threading.Event, state: dict[str, str]) -> None:
    """The panel in headless chromium with its 3D view on, as a user leaves it open."""
    from playwright.sync_api import sync_playwright

    from tests.browser.conftest import ARGS, CHROMIUM

    try:
        with sync_playwright() as pw:
            b = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS, headless=True)
            pg = b.new_context(viewport={"width": 1400, "height": 1000}).new_page()
            pg.goto(url + "/")
            pg.get_by_text("connected", exact=True).wait_for(timeout=30000)
            state["browser"] = "panel connected, 3D view on"
            while not stop.is_set():
                pg.wait_for_timeout(500)
            b.close()
    except Exception as exc:  # reported, not hidden: the load was not there
        state["browser"] = f"failed: {type(exc).__name__}: {exc}"


def _bare(seconds: float, out: Any) -> None:
    """The machine's floor: the same wait, no work, SCHED_FIFO where allowed."""
    import gc

    from smalab.backend.loop.timing import wait_until

    with contextlib.suppress(OSError, AttributeError):
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
    gc.collect()
    gc.freeze()
    n = int(seconds / 0.002)
    late = np.zeros(n)
    t0 = time.perf_counter()
    for k in range(n):
        d = t0 + k * 0.002
        late[k] = (wait_until(d) - d) * 1e6
    out.put(late)


def bare_loop(seconds: float) -> np.ndarray:
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    p = ctx.Process(target=_bare, args=(seconds, q))
    p.start()
    late: np.ndarray = q.get(timeout=seconds + 60)
    p.join()
    return late


def describe_lateness(late: np.ndarray) -> str:
    if len(late) == 0:
        return "no ticks"
    return (
        f"p50 {np.percentile(late, 50):.1f} µs, p99 {np.percentile(late, 99):.1f} µs, "
        f"p99.9 {np.percentile(late, 99.9):.1f} µs, max {late.max() / 1000:.1f} ms; "
        f"late > 1 ms: {int(np.sum(late > 1000))} ({100 * np.mean(late > 1000):.3f} %), "
        f"> 10 ms: {int(np.sum(late > 10000))}, > 50 ms: {int(np.sum(late > 50000))}"
    )


def proc_counters(pid: int) -> dict[str, Any]:
    """The loop process's faults, context switches, CPU time and threads, from /proc."""
    with open(f"/proc/{pid}/stat") as fh:
        f = fh.read().rsplit(")", 1)[1].split()
    status: dict[str, str] = {}
    with open(f"/proc/{pid}/status") as fh:
        for line in fh:
            k, _, v = line.partition(":")
            status[k] = v.strip()
    threads = []
    for tid in sorted(os.listdir(f"/proc/{pid}/task")):
        with contextlib.suppress(OSError), open(f"/proc/{pid}/task/{tid}/comm") as fh:
            threads.append(fh.read().strip())
    tick = os.sysconf("SC_CLK_TCK")
    return {
        "minflt": int(f[7]),
        "majflt": int(f[9]),
        "cpu_s": (int(f[11]) + int(f[12])) / tick,
        "voluntary_ctxt": int(status.get("voluntary_ctxt_switches", 0)),
        "involuntary_ctxt": int(status.get("nonvoluntary_ctxt_switches", 0)),
        "threads": threads,
    }


@contextlib.contextmanager
def started(srv: Server) -> Iterator[Server]:
    """A server up, waiting as long as a starved machine needs (minutes, not the tests' 60 s)."""
    try:
        srv.start(wait=False)
        srv.wait_healthy(timeout_s=600.0)
        yield srv
    finally:
        srv.stop()


@contextlib.contextmanager
def maybe_second_server(on: bool, seconds: float) -> Iterator[Server | None]:
    if not on:
        yield None
        return
    with tempfile.TemporaryDirectory() as tmp, started(Server(Path(tmp), speed=20.0)) as srv:
        traj = srv.upload({"kind": "steps", "steps": [{"T_C": 45, "hold_s": 20 * (seconds + 120)}]})
        srv.start_run(traj["id"])
        yield srv


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--readers", type=int, default=10, help="WebSocket clients reading telemetry")
    parser.add_argument("--silent", type=int, default=0, help="WebSocket clients that never read")
    parser.add_argument("--rps", type=float, default=50.0)
    parser.add_argument("--browser", action="store_true", help="the panel with its 3D view in chromium")
    parser.add_argument("--second-server", action="store_true", help="another server at 20x, running")
    parser.add_argument("--sim-speed", type=float, default=1.0)
    parser.add_argument("--no-baseline", action="store_true", help="skip the bare-loop baseline")
    args = parser.parse_args()
    print(f"machine: {describe()}; load average {os.getloadavg()[0]:.1f} at the start")
    if not args.no_baseline:
        base = bare_loop(min(args.seconds, 30.0))
        print(f"baseline, a bare 500 Hz wait loop, {len(base)} ticks: {describe_lateness(base)}")
    ctx = mp.get_context("spawn")
    with (
        tempfile.TemporaryDirectory() as tmp,
        started(Server(Path(tmp), speed=args.sim_speed)) as srv,
        maybe_second_server(args.second_server, args.seconds),
    ):
        hold_s = args.sim_speed * (args.seconds + 120)
        traj = srv.upload({"kind": "steps", "steps": [{"T_C": 45, "hold_s": hold_s}]})
        srv.start_run(traj["id"])
        stop = threading.Event()
        state: dict[str, str] = {}
        threads = []
        if args.browser:
            threads.append(threading.Thread(target=browser_load, args=(srv.url, stop, state)))
            threads[-1].start()
            end = time.monotonic() + 60
            while "browser" not in state and time.monotonic() < end:
                time.sleep(0.2)
        time.sleep(2.0)  # the run is going
        pid = int(srv.http.get("/api/health").json()["loop"]["pid"])
        silent = [SilentSocket(srv) for _ in range(args.silent)]
        out = ctx.Queue()
        n_proc = max(1, min(4, args.readers // 10))
        sizes = [args.readers // n_proc + (1 if i < args.readers % n_proc else 0) for i in range(n_proc)]
        procs = [
            ctx.Process(target=_reader_process, args=(srv.ws_url, args.seconds, n, i == 0, out))
            for i, n in enumerate(sizes)
        ]
        for p in procs:
            p.start()
        counts: dict[str, int] = {}
        threads.append(threading.Thread(target=rest_load, args=(srv.url, args.rps, stop, counts)))
        threads[-1].start()
        before = proc_counters(pid)
        load0 = os.getloadavg()[0]
        runs_restarted = 0
        end = time.monotonic() + args.seconds
        while time.monotonic() < end:
            time.sleep(1.0)
            h = srv.http.get("/api/health").json()
            if h["safety"]["tripped"]:  # count it (reader 0 saw the event), reset, go on
                srv.http.post("/api/reset")
                with contextlib.suppress(AssertionError):
                    srv.start_run(traj["id"])
                    runs_restarted += 1
        after = proc_counters(pid)
        results = [out.get(timeout=60) for _ in range(args.readers)]
        for p in procs:
            p.join(30)
        stop.set()
        for t in threads:
            t.join(30)
        health = srv.http.get("/api/health").json()
        silent_closes = []
        for s in silent:
            with contextlib.suppress(Exception):
                silent_closes.append(s.read_close(timeout_s=5.0))
            s.close()
        log_text = srv.log.read_text(errors="replace")
    dropped_clients = sum("telemetry client" in ln and " dropped: " in ln for ln in log_text.splitlines())
    first = next(r for r in results if r["ticks"])
    late = np.array(first["lateness_us"])
    ticks = np.array(first["ticks"])
    gaps = int(np.sum(np.diff(ticks) != 1)) if len(ticks) > 1 else -1
    latency_ms = np.array([x for r in results for x in r["latency_s"]]) * 1000
    print(
        f"load: {args.readers} reading + {args.silent} silent WebSocket clients, {args.rps:g} REST "
        f"requests/s, browser {state.get('browser', 'off')}, second server "
        f"{'on' if args.second_server else 'off'}, sim speed {args.sim_speed:g}x, for {args.seconds:g} s; "
        f"load average {load0:.1f} -> {os.getloadavg()[0]:.1f}"
    )
    print(f"REST answers: {counts}")
    per_wake = "" if args.sim_speed <= 1 else " (one lateness per wake, the other ticks of a wake read 0)"
    print(f"loop lateness under load, {len(late)} ticks{per_wake}: {describe_lateness(late)}")
    print(f"trips: {first['trips']} seen by a reader (runs restarted {runs_restarted})")
    print(f"telemetry: {gaps} gaps in the ticks one client received")
    if len(latency_ms):
        print(
            f"telemetry latency, sample to client, {args.readers} readers, {len(latency_ms)} samples: "
            f"p50 {np.percentile(latency_ms, 50):.1f} ms, p95 {np.percentile(latency_ms, 95):.1f} ms, "
            f"max {latency_ms.max():.1f} ms"
        )
    closed = [r["closed"] for r in results if r["closed"]]
    print(f"readers closed by the server: {len(closed)} {closed[:2]}")
    print(f"silent clients' close frames: {silent_closes}; server log: {dropped_clients} clients dropped")
    print(
        f"loop process over the window: threads {after['threads']}, minor faults "
        f"{after['minflt'] - before['minflt']}, major faults {after['majflt'] - before['majflt']}, "
        f"involuntary context switches {after['involuntary_ctxt'] - before['involuntary_ctxt']}, "
        f"voluntary {after['voluntary_ctxt'] - before['voluntary_ctxt']}, "
        f"CPU {after['cpu_s'] - before['cpu_s']:.1f} s"
    )
    print(f"health loop: {json.dumps({k: v for k, v in health['loop'].items() if k != 'pid'})}")


if __name__ == "__main__":
    main()
