"""The instrument through its API: a real `smalab serve` process, real HTTP
and WebSocket clients, real files on disk."""

from __future__ import annotations

import csv
import io
import json
import os
import signal
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest
from websockets.sync.client import ClientConnection

from smalab.backend import metrics
from smalab.backend.headless import RunSetup, run
from smalab.backend.trajectories import parse_json, sample
from tests.server import Server, messages, telemetry

STEPS = {
    "kind": "steps",
    "name": "two steps",
    "steps": [{"T_C": 35, "hold_s": 40}, {"T_C": 40, "hold_s": 30}],
}
LONG = {"kind": "steps", "steps": [{"T_C": 45, "hold_s": 600}]}


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    with Server(tmp_path_factory.mktemp("api"), speed=20.0) as srv:
        yield srv


@pytest.fixture(autouse=True)
def _clean_rig(request: pytest.FixtureRequest) -> Iterator[None]:
    """Leave the shared server untripped and idle for the next test."""
    yield
    if "server" in request.fixturenames:
        srv: Server = request.getfixturevalue("server")
        for r in srv.http.get("/api/runs").json()["data"]:
            if r["state"] in ("queued", "planning", "running"):
                srv.http.post(f"/api/runs/{r['id']}/stop")
        srv.http.post("/api/reset")
        srv.wait_for(lambda h: not h["safety"]["tripped"] and h["run_id"] is None)


def messages_until(
    ws: ClientConnection, enough: Callable[[list[dict[str, Any]]], bool], timeout_s: float
) -> list[dict[str, Any]]:
    """Messages until `enough` of them came (or `timeout_s` passed): waits on what arrives, not a clock."""
    out: list[dict[str, Any]] = []
    end = time.monotonic() + timeout_s
    while not enough(out) and time.monotonic() < end:
        try:
            out.append(json.loads(ws.recv(timeout=max(end - time.monotonic(), 0.01))))
        except TimeoutError:
            break
    return out


def test_health(server: Server) -> None:
    h = server.wait_for(lambda h: h["loop"]["ticks"] > 0)
    assert h["status"] == "ok" and h["driver"] == "sim"
    loop = h["loop"]
    assert loop["rate_hz"] == 500.0 and loop["ticks"] > 0
    assert set(loop["lateness_us"]) == {"p50", "p99", "p999", "max"}
    assert h["safety"]["tripped"] is False


def test_upload_run_telemetry_csv_and_figures_agree_with_simulate(server: Server) -> None:
    traj = server.upload(STEPS)
    assert traj["preview"]["T_C"][:2] == [35.0, 40.0] and traj["duration_s"] == 70.0
    with telemetry(server) as ws:
        run_ = server.start_run(traj["id"], seed=7)
        got = messages_until(ws, lambda got: sum(m["type"] == "telemetry" for m in got) >= 20, 60.0)
    batches = [m for m in got if m["type"] == "telemetry"]
    assert len(batches) >= 20  # about 50 a second; counted, not timed (a busy machine batches more ticks)
    # Every tick, none missing, except where the hub skipped batches older than its
    # age bound (a starved server) and said how many in `dropped`.
    for a, b in zip(batches, batches[1:], strict=False):
        assert b["tick"][0] == a["tick"][-1] + 1 or b["dropped"] > 0, (a["tick"][-1], b["tick"][0])
    assert any(m["type"] == "run_event" and m["kind"] == "run_started" for m in got)
    assert any(any(b["running"]) for b in batches)

    done = server.wait_run(run_["id"])
    assert done["state"] == "complete" and done["progress"] == 1.0
    r = server.http.get(f"/api/runs/{run_['id']}/data.csv")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    rows = list(csv.DictReader(io.StringIO(r.text)))
    assert len(rows) == round(70 / 0.002)
    col = {k: np.array([float(row[k]) for row in rows]) for k in rows[0]}
    again = metrics.compute(
        "steps",
        col["t_traj_s"],
        col["T_ref_C"],
        col["T_meas_C"],
        col["T_true_C"],
        col["strain_model"],
        col["strain_measured"],
        np.array([0.0, 40.0]),
        0.002,
    )
    served = done["metrics"][0]
    assert again.rms_temperature_error_C == pytest.approx(served["rms_temperature_error_C"], rel=1e-3)
    setup = RunSetup(seed=7)
    simulated = run([sample(parse_json(STEPS), setup.limits())], setup).metrics[0]
    assert served["rms_temperature_error_C"] == pytest.approx(simulated.rms_temperature_error_C, rel=1e-9)
    assert served["rms_strain_error"] == pytest.approx(simulated.rms_strain_error, rel=1e-9)
    assert served["steps_reached"] == simulated.steps_reached == 2

    h5 = server.http.get(f"/api/runs/{run_['id']}/data.h5")
    assert h5.status_code == 200
    with h5py.File(io.BytesIO(h5.content), "r") as f:
        assert f.attrs["state"] == "complete"
        assert len(f["T_meas_C"]) == len(rows)
        for key in ("config", "gains", "trajectory", "version"):
            assert key in f.attrs
        kinds = [json.loads(e.rstrip(b"\0"))["kind"] for e in f["events"][:]]
        assert "run_started" in kinds and "run_ended" in kinds


def test_the_3d_view_follows_telemetry_and_replays_a_run(server: Server) -> None:
    short = server.upload({"kind": "steps", "steps": [{"T_C": 50, "hold_s": 60}]})
    run_ = server.start_run(short["id"])
    # Redrawn during the run (about 30 a second from its own thread; a busy machine gives fewer,
    # so wait for 20 redraws rather than time a rate).
    u0 = server.http.get("/api/view").json()["updates"]
    deadline = time.monotonic() + 20
    while server.http.get("/api/view").json()["updates"] < u0 + 20 and time.monotonic() < deadline:
        time.sleep(0.1)
    assert server.http.get("/api/view").json()["updates"] >= u0 + 20
    done = server.wait_run(run_["id"])
    v = server.http.get("/api/view").json()
    assert v["url"] == "/view/"  # proxied on the API's own port (viser itself on loopback)
    assert v["wires"][0]["curvature_model_per_mm"] > 0.02  # bent by the run (straight is ~0)
    r = server.http.post(f"/api/runs/{done['id']}/replay", json={"speed": 20})
    assert r.status_code == 202
    deadline = time.monotonic() + 5
    while server.http.get("/api/view").json()["replaying"] != done["id"] and time.monotonic() < deadline:
        time.sleep(0.05)
    assert server.http.get("/api/view").json()["replaying"] == done["id"]
    assert server.http.post("/api/runs/999999/replay", json={"speed": 1}).status_code == 404


def test_downloads_while_a_run_goes(server: Server) -> None:
    run_ = server.start_run(server.upload(LONG)["id"])
    time.sleep(1.5)
    h5 = server.http.get(f"/api/runs/{run_['id']}/data.h5")
    assert h5.status_code == 200
    with h5py.File(io.BytesIO(h5.content)) as f:
        assert f.attrs["state"] == "running (snapshot)" and len(f["T_meas_C"]) > 1000
    c = server.http.get(f"/api/runs/{run_['id']}/data.csv")
    assert c.status_code == 200 and c.text.count("\n") > 1000
    assert 0 < server.http.get(f"/api/runs/{run_['id']}").json()["progress"] < 1


def test_multipart_csv_upload(server: Server) -> None:
    files = {"file": ("ramp.csv", "t_s,T_C\n0,40\n20,45\n", "text/csv")}
    r = server.http.post("/api/trajectories", files=files)
    assert r.status_code == 201, r.text
    assert r.json()["kind"] == "table" and r.json()["name"] == "ramp"


def test_preview_validates_without_storing(server: Server) -> None:
    before = server.http.get("/api/trajectories").json()["count"]
    spec = {"kind": "polynomial", "coefficients": [40, 0.1], "duration_s": 20, "sample_s": 2}
    r = server.http.post("/api/trajectories/preview", json=spec)
    assert r.status_code == 200 and r.json()["preview"]["T_C"][:2] == [40.0, 40.2]
    bad = server.http.post(
        "/api/trajectories/preview", json={**spec, "coefficients": [40, 2.0], "duration_s": 10}
    )
    assert bad.status_code == 422 and "quasi-static" in bad.json()["detail"]
    assert server.http.get("/api/trajectories").json()["count"] == before
    rig = server.http.get("/api/rig").json()
    assert rig["ambient_C"] == 22.0 and rig["a2_per_s"] == 0.047 and rig["quasi_static_C_per_s"] == 1.6


def _state(server: Server) -> tuple[Any, Any, Any]:
    return (
        server.http.get("/api/trajectories").json()["count"],
        server.http.get("/api/runs").json()["count"],
        server.http.get("/api/gains").json(),
    )


@pytest.mark.parametrize(
    ("method", "path", "kwargs", "status", "words"),
    [
        (
            "post",
            "/api/trajectories",
            {"content": '{"kind": "steps", "steps": [{"T_C": NaN, "hold_s": 5}]}'},
            422,
            "T_C",
        ),
        (
            "post",
            "/api/trajectories",
            {"json": {"kind": "steps", "steps": [{"T_C": 40, "hold_s": 5}], "x": 1}},
            422,
            "x",
        ),
        (
            "post",
            "/api/trajectories",
            {"json": {"kind": "steps", "steps": [{"T_C": 120, "hold_s": 5}]}},
            422,
            "limit",
        ),
        (  # the wire straightening again as it cools: no load on the sim rig (issue 11 §1)
            "post",
            "/api/trajectories",
            {
                "json": {
                    "kind": "table",
                    "variable": "strain",
                    "t_s": [0, 20, 60],
                    "values": [0.015, 0.006, 0.015],
                }
            },
            422,
            "a one-way wire keeps its shape as it cools",
        ),
        ("post", "/api/trajectories", {"content": "{not json"}, 422, "not valid JSON"),
        ("post", "/api/trajectories", {"json": [1, 2]}, 422, "JSON object"),
        (
            "post",
            "/api/trajectories",
            {"files": {"file": ("a.csv", "t_s,T_C\n0,40\n1,zz\n", "text/csv")}},
            422,
            "line 3",
        ),
        (
            "post",
            "/api/trajectories",
            {"files": {"file": ("a.json", b"\xff\xfe\x00", "application/json")}},
            422,
            "UTF-8",
        ),
        (
            "post",
            "/api/trajectories",
            {"content": "hello", "headers": {"content-type": "text/plain"}},
            415,
            "json",
        ),
        ("post", "/api/trajectories", {"content": "x" * (33 * 1024 * 1024)}, 413, "limit"),
        ("post", "/api/runs", {"json": {"trajectory_id": 999999}}, 404, "no trajectory"),
        ("post", "/api/runs", {"json": {"trajectory_id": 1, "controller": "magic"}}, 422, "controller"),
        ("post", "/api/runs", {"json": {"trajectory_id": 1, "colour": "red"}}, 422, "colour"),
        # booleans are JSON's true/false only: not "yes", not 1 (pydantic's lax mode took both as true)
        (
            "post",
            "/api/runs",
            {"json": {"trajectory_id": 1, "preheat": "yes"}},
            422,
            "preheat: Input should be a valid boolean",
        ),
        (
            "post",
            "/api/runs",
            {"json": {"trajectory_id": 1, "preheat": 1}},
            422,
            "preheat: Input should be a valid boolean",
        ),
        (
            "post",
            "/api/runs",
            {"json": {"joints": {"trajectory_id": 1, "stretch": "yes"}}},
            422,
            "joints.stretch: Input should be a valid boolean",
        ),
        (
            "post",
            "/api/trajectories",
            {"json": {"kind": "steps", "steps": [{"T_C": 40, "hold_s": 5}], "allow_fast": "yes"}},
            422,
            "allow_fast",
        ),
        (
            "post",
            "/api/trajectories",
            {"json": {"kind": "steps", "steps": [{"T_C": 40, "hold_s": 5}], "allow_fast": 1}},
            422,
            "allow_fast",
        ),
        # a number is a number in a trajectory: true or "45" is not read as 1.0 or 45.0
        (
            "post",
            "/api/trajectories",
            {"json": {"kind": "steps", "steps": [{"T_C": 45, "hold_s": True}]}},
            422,
            "hold_s: Input should be a valid number",
        ),
        (
            "post",
            "/api/trajectories",
            {"json": {"kind": "steps", "steps": [{"T_C": "45", "hold_s": 5}]}},
            422,
            "T_C: Input should be a valid number",
        ),
        (
            "post",
            "/api/trajectories",
            {"json": {"kind": "open_loop", "width_ms": True, "duration_s": 5}},
            422,
            "width_ms",
        ),
        (
            "post",
            "/api/trajectories",
            {"json": {"kind": "polynomial", "coefficients": [40, False], "duration_s": 10}},
            422,
            "coefficients",
        ),
        ("patch", "/api/gains", {"json": {"paper": {"kp": -1}}}, 422, "kp"),
        ("patch", "/api/gains", {"json": {"paper": {"kp": 1e9}}}, 422, "kp"),
        ("patch", "/api/gains", {"content": '{"paper": {"kd": Infinity}}'}, 422, "kd"),
        ("patch", "/api/gains", {"json": {"paper": {"kq": 1}}}, 422, "kq"),
        ("get", "/api/runs/424242", {}, 404, "no run"),
        ("get", "/api/runs/0", {}, 422, "rid"),
        ("get", "/api/trajectories/99999", {}, 404, "no trajectory"),
        ("delete", "/api/trajectories/99999", {}, 404, "no trajectory"),
    ],
)
def test_bad_input_is_a_4xx_in_words_and_changes_nothing(
    server: Server, method: str, path: str, kwargs: dict[str, Any], status: int, words: str
) -> None:
    if "content" in kwargs and "headers" not in kwargs:
        kwargs = {**kwargs, "headers": {"content-type": "application/json"}}
    server.upload(STEPS)  # so that trajectory 1 exists
    before = _state(server)
    r = server.http.request(method.upper(), path, **kwargs)
    assert r.status_code == status, r.text
    assert words in r.json()["detail"]
    assert _state(server) == before


def test_emergency_stop_turns_outputs_off_within_one_tick(server: Server) -> None:
    traj = server.upload(LONG)
    with telemetry(server) as ws:
        run_ = server.start_run(traj["id"])
        time.sleep(1.0)
        assert server.http.post("/api/estop").status_code == 200
        got = messages(ws, 1.5)
    trip = next(m for m in got if m["type"] == "safety_event" and m["kind"] == "tripped")
    assert "emergency stop" in trip["reason"]
    rows = [(t, sw[0], tr) for b in got if b["type"] == "telemetry" for t, sw, tr in
            zip(b["tick"], zip(*b["switch"], strict=True), b["tripped"], strict=True)]  # fmt: skip
    after = [sw for t, sw, _ in rows if t >= trip["tick"]]
    assert after and not any(after)  # off from the tick the stop arrived at
    assert all(tr for t, _, tr in rows if t >= trip["tick"])
    assert any(sw for t, sw, _ in rows if t < trip["tick"])  # it was heating before
    done = server.wait_run(run_["id"])
    assert done["state"] == "tripped" and "emergency stop" in done["reason"]
    h = server.http.get("/api/health").json()
    assert h["safety"]["tripped"] and "emergency stop" in h["safety"]["reason"]
    # latched: no run starts until reset
    r = server.http.post("/api/runs", json={"trajectory_id": traj["id"]})
    assert r.status_code == 409 and "reset" in r.json()["detail"]
    server.http.post("/api/reset")
    server.wait_for(lambda h: not h["safety"]["tripped"])


def test_gain_change_lands_at_the_next_period_and_in_the_file(server: Server) -> None:
    traj = server.upload(STEPS)
    with telemetry(server) as ws:
        run_ = server.start_run(traj["id"])
        time.sleep(0.5)
        r = server.http.patch("/api/gains", json={"paper": {"kp": 61.5}})
        assert r.status_code == 200 and r.json()["paper"]["kp"] == 61.5
        got = messages(ws, 1.0)
    started = next(m for m in got if m["type"] == "run_event" and m["kind"] == "run_started")
    applied = next(m for m in got if m["type"] == "run_event" and m["kind"] == "gains_applied")
    assert applied["data"]["paper"]["kp"] == 61.5
    assert (applied["tick"] - started["tick"]) % 100 == 0  # a PWM period boundary (200 ms)
    assert server.http.get("/api/gains").json()["paper"]["kp"] == 61.5
    server.http.post(f"/api/runs/{run_['id']}/stop")
    done = server.wait_run(run_["id"])
    assert done["state"] == "stopped"
    with h5py.File(io.BytesIO(server.http.get(f"/api/runs/{run_['id']}/data.h5").content)) as f:
        events = [json.loads(e.rstrip(b"\0")) for e in f["events"][:]]
    ev = next(e for e in events if e["kind"] == "gains_applied")
    assert ev["paper"]["kp"] == 61.5 and ev["tick"] == applied["tick"]
    server.http.patch("/api/gains", json={"paper": {"kp": 55}})


def test_a_stall_on_the_sim_slows_its_clock_and_does_not_trip(server: Server) -> None:
    # A test-only command blocks the loop for 120 ms: past the 50 ms a real
    # driver's loop trips at (tests/hardware/test_serial_rig.py). The simulated
    # rig did not wait: its clock fell behind, and health says so.
    run_ = server.start_run(server.upload(LONG)["id"])
    h0 = server.wait_for(lambda h: h["run_id"] == run_["id"] and h["loop"]["sim_clock"] is not None)
    r = server.http.post("/api/test/stall", json={"ms": 120})
    assert r.status_code == 200
    slowed0 = h0["loop"]["sim_clock"]["slowed_s"]
    h = server.wait_for(lambda h: h["loop"]["sim_clock"]["slowed_s"] >= slowed0 + 0.1, timeout_s=60)
    assert h["loop"]["sim_clock"]["asked_x"] == 20.0
    assert not h["safety"]["tripped"], h["safety"]
    assert server.http.get(f"/api/runs/{run_['id']}").json()["state"] == "running"
    server.http.post(f"/api/runs/{run_['id']}/stop")
    assert server.wait_run(run_["id"])["state"] == "stopped"


def test_queue_runs_one_after_another(server: Server) -> None:
    short = server.upload({"kind": "steps", "steps": [{"T_C": 30, "hold_s": 10}]})
    a = server.start_run(short["id"])
    b = server.start_run(short["id"])
    assert b["state"] == "queued"
    assert server.wait_run(a["id"])["state"] == "complete"
    assert server.wait_run(b["id"])["state"] == "complete"


def test_a_trip_cancels_the_queue(server: Server) -> None:
    long = server.upload(LONG)
    a = server.start_run(long["id"])
    b = server.start_run(long["id"])
    assert b["state"] == "queued"
    server.http.post("/api/estop")
    assert server.wait_run(a["id"])["state"] == "tripped"
    got = server.wait_run(b["id"])
    assert got["state"] == "stopped" and "tripped" in got["reason"]


def test_lease_one_controller_others_watch(server: Server) -> None:
    r = server.http.post("/api/lease", json={"holder": "alice"})
    assert r.status_code == 200
    token = r.json()["token"]
    try:
        r = server.http.patch("/api/gains", json={"paper": {"kt": 701}})
        assert r.status_code == 423 and "alice" in r.json()["detail"]
        assert server.http.post("/api/lease", json={"holder": "bob"}).status_code == 409
        assert server.http.get("/api/gains").status_code == 200  # watching is free
        # the health says whose the lease is, to the holder only, and reading it renews nothing
        assert server.http.get("/api/health").json()["lease"]["yours"] is False
        assert server.http.get("/api/health", headers={"X-Lease": "not it"}).json()["lease"]["yours"] is False
        # a lease header that is not ASCII is just another wrong one (compare_digest raised: a 500)
        odd = {"X-Lease": "caf\xe9".encode("latin-1")}
        assert server.http.get("/api/health", headers=odd).json()["lease"]["yours"] is False
        assert server.http.patch("/api/gains", json={"paper": {"kt": 701}}, headers=odd).status_code == 423
        assert server.http.post("/api/lease", json={"holder": "bob"}, headers=odd).status_code == 409
        assert server.http.request("DELETE", "/api/lease", headers=odd).status_code == 423
        left = server.http.get("/api/health").json()["lease"]["expires_in_s"]
        time.sleep(1.5)
        mine = server.http.get("/api/health", headers={"X-Lease": token}).json()["lease"]
        assert mine["yours"] is True and mine["expires_in_s"] < left
        assert server.http.post("/api/estop").status_code == 200  # and so is the emergency stop
        r = server.http.patch("/api/gains", json={"paper": {"kt": 701}}, headers={"X-Lease": token})
        assert r.status_code == 200
        assert server.http.post("/api/reset", headers={"X-Lease": token}).status_code == 200
        server.http.patch("/api/gains", json={"paper": {"kt": 700}}, headers={"X-Lease": token})
    finally:
        assert server.http.request("DELETE", "/api/lease", headers={"X-Lease": token}).status_code == 204
    assert server.http.patch("/api/gains", json={"paper": {"kt": 700}}).status_code == 200


def test_the_loop_process_dying_is_restarted_latched_off(server: Server) -> None:
    pid = server.http.get("/api/health").json()["loop"]["pid"]
    os.kill(pid, signal.SIGKILL)
    h = server.wait_for(lambda h: h["loop"]["restarts"] >= 1 and h["status"] == "ok")
    assert h["loop"]["pid"] != pid
    assert h["safety"]["tripped"] and "died" in h["safety"]["reason"]
    server.http.post("/api/reset")
    server.wait_for(lambda h: not h["safety"]["tripped"])


def test_sigkill_mid_run_leaves_a_readable_incomplete_file(tmp_path: Path) -> None:
    srv = Server(tmp_path, speed=1.0).start()
    try:
        traj = srv.upload(LONG)
        run_ = srv.start_run(traj["id"])
        srv.wait_for(lambda h: h["run_id"] == run_["id"])
        t_run = time.monotonic()
        time.sleep(3.0)
        loop_pid = srv.http.get("/api/health").json()["loop"]["pid"]
        srv.kill()
        elapsed = time.monotonic() - t_run
        # the loop process notices and goes (outputs off with it)
        end = time.monotonic() + 5
        while time.monotonic() < end and _alive(loop_pid):
            time.sleep(0.05)
        assert not _alive(loop_pid)
    finally:
        srv.stop()
    again = Server(tmp_path, speed=1.0).start()
    try:
        got = again.http.get(f"/api/runs/{run_['id']}").json()
        assert got["state"] == "incomplete" and "server stopped" in got["reason"]
        path = tmp_path / "runs" / f"run-{run_['id']:06d}.h5"
        assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == [path.name]
        with h5py.File(path, "r") as f:  # a plain open: the file was repaired
            n = len(f["T_meas_C"])
            assert f.attrs["state"] == "incomplete"
        assert n >= (elapsed - 1.0) * 500  # at most one second lost
        assert again.http.get(f"/api/runs/{run_['id']}/data.csv").status_code == 200
    finally:
        again.stop()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie is dead too
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split()[2] != "Z"
    except OSError:
        return False


def test_beyond_loopback_needs_a_token(tmp_path: Path) -> None:
    srv = Server(tmp_path / "a", host="0.0.0.0")
    srv.start(wait=False)
    assert srv.proc is not None
    assert srv.proc.wait(30) == 2
    assert "SMALAB_AUTH_TOKEN" in srv.log.read_text()
    token = "t" * 24
    with Server(tmp_path / "b", host="0.0.0.0", SMALAB_AUTH_TOKEN=token) as srv2:
        assert srv2.http.get("/api/health").status_code == 200  # reading is open
        r = srv2.http.patch("/api/gains", json={"paper": {"kp": 50}})
        assert r.status_code == 401
        r = srv2.http.patch(
            "/api/gains", json={"paper": {"kp": 50}}, headers={"Authorization": f"Bearer {token}"}
        )
        assert r.status_code == 200


def test_openapi_is_complete(server: Server) -> None:
    spec = server.http.get("/openapi.json").json()
    paths = spec["paths"]
    for p in (
        "/api/health",
        "/api/trajectories",
        "/api/trajectories/{tid}",
        "/api/runs",
        "/api/runs/{rid}",
        "/api/runs/{rid}/stop",
        "/api/runs/{rid}/data.csv",
        "/api/runs/{rid}/data.h5",
        "/api/gains",
        "/api/estop",
        "/api/reset",
        "/api/lease",
        "/api/trajectories/preview",
        "/api/rig",
    ):
        assert p in paths, p
    assert "examples" in json.dumps(paths["/api/trajectories"]["post"])
    assert "/api/test/stall" not in paths  # test-only, never advertised
