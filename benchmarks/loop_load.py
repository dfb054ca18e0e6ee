"""The loop's timing under load, and telemetry latency.

    python -m benchmarks.loop_load [--seconds 60] [--clients 10] [--rps 50]

Starts `smalab serve` (simulated rig, real time: 500 Hz), runs a long
trajectory, and for `--seconds` keeps `--clients` WebSocket clients reading
telemetry and `--rps` REST requests a second going. Every tick's lateness
comes with the telemetry, so the percentiles are over exactly the loaded
window. Telemetry latency is, per sample, the client's receive time minus the
loop's wall clock at that tick (same machine, same clock).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import httpx
import numpy as np
from websockets.sync.client import connect

from benchmarks.machine import describe
from tests.server import Server


def ws_client(url: str, stop: threading.Event, out: dict[str, list[float]], keep_lateness: bool) -> None:
    lat: list[float] = []
    late: list[float] = []
    ticks: list[int] = []
    with connect(url, max_size=2**26) as ws:
        while not stop.is_set():
            try:
                text = ws.recv(timeout=1.0)
            except TimeoutError:
                continue
            now = time.time()
            msg = json.loads(text)
            if msg["type"] != "telemetry":
                continue
            lat.extend(now - w for w in msg["wall_s"])
            if keep_lateness:
                late.extend(msg["lateness_us"])
                ticks.extend(msg["tick"])
    out.setdefault("latency_s", []).extend(lat)
    if keep_lateness:
        out["lateness_us"] = late
        out["ticks"] = [float(t) for t in ticks]


def rest_load(url: str, rps: float, stop: threading.Event, counts: dict[str, int]) -> None:
    paths = ["/api/health", "/api/runs", "/api/gains", "/api/trajectories"]
    with httpx.Client(base_url=url, timeout=10) as http:
        k = 0
        t0 = time.perf_counter()
        while not stop.is_set():
            r = http.get(paths[k % len(paths)])
            counts[str(r.status_code)] = counts.get(str(r.status_code), 0) + 1
            k += 1
            time.sleep(max(0.0, t0 + k / rps - time.perf_counter()))


def _bare(seconds: float, out: Any) -> None:
    """The machine's floor: the same wait, no work, SCHED_FIFO where allowed."""
    import contextlib
    import gc
    import os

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
    return (
        f"p50 {np.percentile(late, 50):.1f} µs, p99 {np.percentile(late, 99):.1f} µs, "
        f"p99.9 {np.percentile(late, 99.9):.1f} µs, max {late.max():.1f} µs; "
        f"late by more than 1 ms: {int(np.sum(late > 1000))} ({100 * np.mean(late > 1000):.4f} %)"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--clients", type=int, default=10)
    parser.add_argument("--rps", type=float, default=50.0)
    parser.add_argument("--no-baseline", action="store_true", help="skip the bare-loop baseline")
    args = parser.parse_args()
    print(f"machine: {describe()}")
    if not args.no_baseline:
        base = bare_loop(args.seconds)
        print(f"baseline, a bare 500 Hz wait loop with no load, {len(base)} ticks: {describe_lateness(base)}")
    with tempfile.TemporaryDirectory() as tmp, Server(Path(tmp), speed=1.0) as srv:
        traj = srv.upload({"kind": "steps", "steps": [{"T_C": 45, "hold_s": args.seconds + 60}]})
        srv.start_run(traj["id"])
        time.sleep(2.0)  # the run is going
        stop = threading.Event()
        results: list[dict[str, list[float]]] = [{} for _ in range(args.clients)]
        counts: dict[str, int] = {}
        threads = [
            threading.Thread(target=ws_client, args=(srv.ws_url, stop, results[i], i == 0))
            for i in range(args.clients)
        ]
        threads.append(threading.Thread(target=rest_load, args=(srv.url, args.rps, stop, counts)))
        for t in threads:
            t.start()
        time.sleep(args.seconds)
        stop.set()
        for t in threads:
            t.join(10)
        health = srv.http.get("/api/health").json()
    late = np.array(results[0]["lateness_us"])
    ticks = np.array(results[0]["ticks"])
    gaps = int(np.sum(np.diff(ticks) != 1)) if len(ticks) > 1 else -1
    latency_ms = np.array([x for r in results for x in r.get("latency_s", [])]) * 1000
    print(f"load: {args.clients} WebSocket clients, {args.rps:g} REST requests/s for {args.seconds:g} s")
    print(f"REST answers: {counts}")
    print(f"loop lateness under load, {len(late)} ticks: {describe_lateness(late)}")
    print(f"telemetry: {gaps} gaps in the ticks one client received")
    print(
        f"telemetry latency, sample to client, {len(latency_ms)} samples: "
        f"p50 {np.percentile(latency_ms, 50):.1f} ms, p95 {np.percentile(latency_ms, 95):.1f} ms, "
        f"max {latency_ms.max():.1f} ms"
    )
    print(f"realtime: {health['loop']['realtime']}")


if __name__ == "__main__":
    main()
