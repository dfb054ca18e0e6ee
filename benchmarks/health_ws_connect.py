"""GET /api/health while many telemetry WebSocket clients connect at once.

    python -m benchmarks.health_ws_connect [--clients 50] [--seconds 20] [--sim-speed 20]
                                           [--procs 5] [--no-run]

Starts `smalab serve` (simulated rig) with a long run going, polls /api/health
every 50 ms from this process, and opens `--clients` telemetry sockets at once
from `--procs` client processes (so the clients' own GIL is not what delays the
poller), each reading everything for `--seconds`. Prints each health answer's
time (p50, p99, max) before, during the connects and after, how long the
clients took to connect, and how much telemetry they got.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import shutil
import subprocess
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import httpx
from websockets.sync.client import connect

from benchmarks.machine import describe
from tests.server import Server


def _client(url: str, go_at: float, seconds: float, out: Any, compression: str | None = "deflate") -> None:
    while time.time() < go_at:
        time.sleep(0.001)
    t0 = time.time()
    n = 0
    err: str | None = None
    try:
        with connect(url, max_size=2**26, open_timeout=60, compression=compression) as ws:
            json.loads(ws.recv(timeout=60))  # the status message
            connected = time.time() - t0
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                try:
                    ws.recv(timeout=1.0)
                    n += 1
                except TimeoutError:
                    continue
    except Exception as exc:
        connected, err = time.time() - t0, f"{type(exc).__name__}: {exc}"
    out.put((connected, n, err))


def _clients_process(
    url: str, go_at: float, seconds: float, n: int, out: Any, compression: str | None
) -> None:
    threads = [
        threading.Thread(target=_client, args=(url, go_at, seconds, out, compression)) for _ in range(n)
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join()


def poll_health(url: str, stop: threading.Event, out: list[tuple[float, float, int]]) -> None:
    """(wall time sent, seconds to answer, status) every 50 ms."""
    with httpx.Client(base_url=url, timeout=60.0) as http:
        while not stop.is_set():
            t0 = time.time()
            try:
                code = http.get("/api/health").status_code
            except httpx.HTTPError:
                code = 0
            out.append((t0, time.time() - t0, code))
            stop.wait(0.05)


def pct(xs: list[float], q: float) -> float:
    s = sorted(xs)
    return s[min(len(s) - 1, int(q * len(s)))] if s else float("nan")


def summary(name: str, xs: list[float]) -> str:
    if not xs:
        return f"{name}: none"
    return (
        f"{name}: n={len(xs)} p50 {pct(xs, 0.5) * 1000:.0f} ms, p99 {pct(xs, 0.99) * 1000:.0f} ms, "
        f"max {max(xs) * 1000:.0f} ms"
    )


def run(
    clients: int,
    seconds: float,
    speed: float,
    procs: int,
    with_run: bool,
    compression: str | None = "deflate",
    profile: str | None = None,
) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as tmp, Server(Path(tmp), speed=speed) as srv:
        if with_run:
            traj = srv.upload({"kind": "steps", "steps": [{"T_C": 40, "hold_s": 80000}]})
            srv.start_run(traj["id"])
        stop = threading.Event()
        polls: list[tuple[float, float, int]] = []
        poller = threading.Thread(target=poll_health, args=(srv.url, stop, polls))
        poller.start()
        time.sleep(3.0)
        go_at = time.time() + 2.0
        spy = None
        if profile:  # the server process's stacks over the connects (py-spy, collapsed stacks)
            exe = shutil.which("py-spy") or str(Path(__import__("sys").executable).parent / "py-spy")
            assert srv.proc is not None
            spy = subprocess.Popen(
                [exe, "record", "-p", str(srv.proc.pid), "-d", "12", "-r", "200", "-f", "raw", "-o", profile],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        out: Any = mp.get_context("spawn").Queue()
        per = [clients // procs + (1 if k < clients % procs else 0) for k in range(procs)]
        ps = [
            mp.get_context("spawn").Process(
                target=_clients_process, args=(srv.ws_url, go_at, seconds, n, out, compression)
            )
            for n in per
            if n
        ]
        for p in ps:
            p.start()
        results = [out.get(timeout=seconds + 180) for _ in range(clients)]
        for p in ps:
            p.join(30)
        done_at = time.time()
        if spy is not None:
            spy.wait(60)
        time.sleep(2.0)
        stop.set()
        poller.join(60)
        before = [d for t, d, _ in polls if t < go_at]
        during = [d for t, d, _ in polls if go_at <= t < go_at + 10.0]
        after = [d for t, d, _ in polls if t >= go_at + 10.0 and t < done_at]
        slowest = sorted(((d, t - go_at) for t, d, _ in polls), reverse=True)[:5]
        return {
            "slowest": slowest,
            "before": before,
            "during": during,
            "after": after,
            "failed_polls": sum(1 for _, _, c in polls if c != 200),
            "connect_s": [c for c, _, _ in results],
            "messages": [n for _, n, _ in results],
            "errors": [e for _, _, e in results if e],
            "health": srv.http.get("/api/health").json(),
        }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--clients", type=int, default=50)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--sim-speed", type=float, default=20.0)
    ap.add_argument("--procs", type=int, default=5)
    ap.add_argument("--no-run", action="store_true")
    ap.add_argument(
        "--profile", default=None, help="py-spy's collapsed stacks of the server, to this file (needs py-spy)"
    )
    ap.add_argument(
        "--no-compression", action="store_true", help="clients that do not offer permessage-deflate"
    )
    a = ap.parse_args()
    print(describe())
    r = run(
        a.clients,
        a.seconds,
        a.sim_speed,
        a.procs,
        not a.no_run,
        None if a.no_compression else "deflate",
        a.profile,
    )
    print(f"{a.clients} clients at once, sim speed {a.sim_speed}x, run going: {not a.no_run}, "
          f"clients offer compression: {not a.no_compression}")  # fmt: skip
    print(summary("health before", r["before"]))
    print(summary("health in the 10 s from the connects", r["during"]))
    print(summary("health after", r["after"]))
    print(f"health polls failed: {r['failed_polls']}")
    print("slowest health answers (s, sent at s from the connects): "
          + ", ".join(f"{d:.2f} at {at:+.1f}" for d, at in r["slowest"]))  # fmt: skip
    print(summary("client connect (to the status message)", r["connect_s"]))
    msgs = r["messages"]
    print(f"messages per client: min {min(msgs)}, median {sorted(msgs)[len(msgs) // 2]}, max {max(msgs)}")
    print(f"client errors: {len(r['errors'])} {r['errors'][:3]}")
    loop = r["health"]["loop"]
    print(f"loop: late {loop['late_ticks']}/{loop['ticks']}, max {loop['lateness_us']['max']:.0f} µs; "
          f"tripped: {r['health']['safety']['reason']}")  # fmt: skip


if __name__ == "__main__":
    main()
