"""A server SIGKILLed mid-run loses no row it had: every row a telemetry client was sent is
in the run's repaired file (the pump records a batch, journal included, before it hands it
to the WebSocket), and the file's events say the server was lost and how the outputs went off."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from websockets.exceptions import ConnectionClosed

from smalab.backend.storage import runfile
from tests.server import Server, telemetry

LONG = {"kind": "steps", "steps": [{"T_C": 45, "hold_s": 600}]}


def _last_tick(msg: dict[str, object], rid: int) -> int:
    ticks = [t for t, r in zip(msg["tick"], msg["run_id"], strict=True) if r == rid]  # type: ignore[call-overload]
    return max(ticks, default=-1)


def test_a_sigkilled_server_loses_no_row_a_client_was_sent(tmp_path: Path) -> None:
    srv = Server(tmp_path).start()  # sim speed 20: about 200 rows a pump batch
    seen, batches = -1, 0
    try:
        rid = srv.start_run(srv.upload(LONG)["id"])["id"]
        srv.wait_for(lambda h: h["run_id"] == rid)
        with telemetry(srv) as ws:
            while batches < 75:  # past a flush or two (0.5 s each) of the run's rows
                msg = json.loads(ws.recv(timeout=30))
                if msg["type"] == "telemetry" and _last_tick(msg, rid) >= 0:
                    seen, batches = max(seen, _last_tick(msg, rid)), batches + 1
            srv.kill()
            try:  # what the server sent before it died: its rows were recorded first
                while True:
                    msg = json.loads(ws.recv(timeout=30))
                    if msg["type"] == "telemetry":
                        seen = max(seen, _last_tick(msg, rid))
            except (ConnectionClosed, TimeoutError):
                pass
    finally:
        srv.stop()
    path = tmp_path / "runs" / f"run-{rid:06d}.h5"
    assert runfile.journal_path(path).exists()  # the killed writer's, for the next start to replay
    again = Server(tmp_path).start()
    try:
        run = again.http.get(f"/api/runs/{rid}").json()
        assert run["state"] == "incomplete" and "server stopped" in run["reason"]
        events = again.http.get(f"/api/runs/{rid}/events").json()["data"]
    finally:
        again.stop()
    attrs, cols, stored = runfile.read(path)
    ticks = cols["tick"].astype(np.int64)
    assert attrs["state"] == "incomplete"
    assert (np.diff(ticks) == 1).all()  # no row missing in between
    assert ticks[-1] >= seen, (int(ticks[-1]), seen)  # none the server had sent is lost
    assert not runfile.journal_path(path).exists()
    lost = [e for e in events if e["kind"] == runfile.LOST_KIND]
    assert len(lost) == 1 and lost[0] == {**stored[-1], "run_t_s": lost[0]["run_t_s"]}
    assert lost[0]["tick"] == ticks[-1] and lost[0]["wall_s"] == cols["wall_s"][-1]
    assert lost[0]["run_t_s"] is not None and abs(lost[0]["run_t_s"] - cols["t_s"][-1]) < 1.0
    assert "turns every output off when the server is gone" in lost[0]["text"]
