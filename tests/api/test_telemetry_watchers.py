"""Many telemetry watchers against a real server: sockets that never read are
dropped with a reason, and they do not make the readers' telemetry late."""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

from smalab.backend.api.telemetry import MAX_AGE_S, SLOW_CLOSE_CODE, STUCK_S
from tests.server import Server, SilentSocket, telemetry

READERS = 4
SILENT = 6
WATCH_S = 15.0


def read_latency(server: Server, seconds: float, out: list[float], errors: list[str]) -> None:
    try:
        with telemetry(server) as ws:
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                try:
                    msg = json.loads(ws.recv(timeout=2.0))
                except TimeoutError:
                    continue
                if msg["type"] == "telemetry":
                    now = time.time()
                    # The newest sample of each batch: how stale what a reader sees is.
                    out.append(now - msg["wall_s"][-1])
    except Exception as exc:  # a reader dropped or failed is the test's failure
        errors.append(f"{type(exc).__name__}: {exc}")


def test_sockets_that_never_read_are_dropped_and_do_not_delay_the_readers(tmp_path: Path) -> None:
    with Server(tmp_path, speed=20.0) as server:
        traj = server.upload({"kind": "steps", "steps": [{"T_C": 45, "hold_s": 2000}]})
        server.start_run(traj["id"])
        silent = [SilentSocket(server) for _ in range(SILENT)]
        try:
            latency: list[list[float]] = [[] for _ in range(READERS)]
            errors: list[str] = []
            readers = [
                threading.Thread(target=read_latency, args=(server, WATCH_S, latency[i], errors))
                for i in range(READERS)
            ]
            for t in readers:
                t.start()
            for t in readers:
                t.join(WATCH_S + 60)
            assert not errors, errors
            for got in latency:
                assert len(got) > 50, len(got)  # about 50 batches a second arrive
                # Later than the age bound plus one busy-machine second: a reader
                # waited on someone else's backlog (before: seconds, growing).
                p95 = sorted(got)[int(0.95 * len(got))]
                assert p95 < MAX_AGE_S + 1.0, p95
            # Each silent socket was dropped by the hub once it took nothing for
            # STUCK_S (the server's log says why). Reading on, it finds the hub's
            # close and reason behind what was buffered, unless it read nothing
            # for so long that uvicorn's keepalive (20 s + 20 s) closed it first.
            closes: list[tuple[int, str] | None] = [None] * SILENT
            threads = [
                threading.Thread(target=lambda i=i: closes.__setitem__(i, silent[i].read_close(90.0)))
                for i in range(SILENT)
            ]
            for t in threads:
                t.start()
            for t in threads:
                t.join(120)
            log = server.log.read_text(errors="replace")
            drops = [ln for ln in log.splitlines() if "telemetry client" in ln and " dropped: too slow" in ln]
            assert len(drops) >= SILENT, log[-2000:]
            assert all(c is not None for c in closes), closes  # closed by the server, none left open
            allowed = ((SLOW_CLOSE_CODE, True), (1011, False))
            for code, reason in (c for c in closes if c is not None):
                assert (code, reason.startswith("too slow")) in allowed, reason
            assert sum(c is not None and c[0] == SLOW_CLOSE_CODE for c in closes) >= 1, closes
            assert STUCK_S < WATCH_S
            assert server.http.get("/api/health").json()["status"] == "ok"
        finally:
            for s in silent:
                s.close()
