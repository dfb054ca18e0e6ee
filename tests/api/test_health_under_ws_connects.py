"""GET /api/health stays answered while 50 telemetry WebSocket clients connect at once to
a real `smalab serve` with a run going (the load of benchmarks/health_ws_connect.py:
the clients in their own processes, the health poller here).

Before (the same machine, 2 cores shared at a load average of 9-14): health answers
took up to 8.8-14.1 s, the event loop compressing every batch once per client
(permessage-deflate) and the pump thread spending ~20 ms of GIL per batch on force
sensing; after (no permessage-deflate, one stacked solve): at most 0.7-2.5 s. The bound
is generous for a busy machine, and well under what it was."""

from __future__ import annotations

from benchmarks.health_ws_connect import run

CLIENTS = 50
BOUND_S = 5.0


def test_health_answers_while_50_telemetry_clients_connect_at_once() -> None:
    r = run(clients=CLIENTS, seconds=12.0, speed=20.0, procs=5, with_run=True)
    assert not r["errors"], r["errors"][:3]
    assert r["failed_polls"] == 0
    polls = r["before"] + r["during"] + r["after"]
    assert len(r["during"]) >= 5, r["during"]  # health kept being answered through the connects
    slowest = max(polls)
    assert slowest < BOUND_S, r["slowest"]
    # Every client got telemetry all along (about 50 batches a second; skipped ones count).
    assert min(r["messages"]) > 100, r["messages"]
    assert r["health"]["safety"]["tripped"] is False, r["health"]["safety"]
