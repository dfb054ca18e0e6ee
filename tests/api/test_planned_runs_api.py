"""The `planned` controller through the run API, on a real server: its heating plan made in the
server before the run (the run `planning` meanwhile), the run, its record; a plan that cannot be
made refused in words with nothing started; an e-stop or a stop while it plans ends it, nothing left."""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import h5py
import psutil
import pytest

from smalab.backend.headless import RunSetup, run
from smalab.backend.trajectories import parse_json, sample
from tests.server import Server, telemetry

# 25 s, 30 to 45 °C: a short polynomial the plan takes a few seconds of CPU for.
SHORT = {"kind": "polynomial", "name": "ramp 30-45", "coefficients": [30.0, 0.6], "duration_s": 25.0}
# 200 s: its plan takes about 20 s of CPU, long enough to stop or e-stop it while it plans.
LONG = {"kind": "polynomial", "name": "ramp 30-50", "coefficients": [30.0, 0.1], "duration_s": 200.0}
MAX_WIDTH_MS = (90 - 1) * 2.0  # the server's: a tick under its duty limit (0.9 of 100 ticks of 2 ms)
TOO_LONG = {
    "kind": "polynomial",
    "name": "ramp 30-50 slow",
    "coefficients": [30.0, 0.05],
    "duration_s": 400.0,
}


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    with Server(tmp_path_factory.mktemp("planned"), speed=20.0) as srv:
        yield srv


def wait_state(srv: Server, rid: int, states: tuple[str, ...], timeout_s: float = 60.0) -> dict[str, Any]:
    end = time.monotonic() + timeout_s
    r: dict[str, Any] = {}
    while time.monotonic() < end:
        r = srv.http.get(f"/api/runs/{rid}").json()
        if r["state"] in states:
            return r
        time.sleep(0.05)
    raise AssertionError(f"run {rid} not in {states} within {timeout_s} s: {r}")


def planning_workers(srv: Server) -> list[psutil.Process]:
    """The server's child processes other than its loop (the planner's worker, while it plans)."""
    assert srv.proc is not None
    kids = psutil.Process(srv.proc.pid).children(recursive=True)
    loop = srv.http.get("/api/health").json()["loop"]["pid"]
    return [k for k in kids if k.pid != loop and k.is_running() and k.status() != psutil.STATUS_ZOMBIE
            and "resource_tracker" not in " ".join(k.cmdline())]  # fmt: skip


def test_a_planned_run_plans_then_runs_as_the_headless_run(server: Server) -> None:
    traj = server.upload(SHORT)
    with telemetry(server) as ws:
        created = server.start_run(traj["id"], controller="planned", seed=7)
        assert created["controller"] == "planned"
        planning = wait_state(server, created["id"], ("planning", "running", "complete"))
        seen: list[dict[str, Any]] = []
        end = time.monotonic() + 60
        while time.monotonic() < end and not any(m.get("kind") == "run_started" for m in seen):
            try:
                seen.append(json.loads(ws.recv(timeout=1)))
            except TimeoutError:
                continue
    kinds = [(m["type"], m.get("kind")) for m in seen if m["type"] == "run_event"]
    assert ("run_event", "planning") in kinds and kinds.index(("run_event", "planning")) < kinds.index(
        ("run_event", "run_started")
    ), kinds
    plan_msg = next(m for m in seen if m.get("kind") == "planning")
    assert plan_msg["run_id"] == created["id"] and plan_msg["data"]["phase"] == "planning"
    assert plan_msg["data"]["estimate_s"] > 0
    if planning["state"] == "planning":  # seen in GET too (a fast machine may be past it)
        assert planning["plan"]["phase"] == "planning" and planning["plan"]["estimate_s"] > 0
        assert planning["started_s"] is None
    done = server.wait_run(created["id"], timeout_s=120)
    assert done["state"] == "complete", done
    plan = done["plan"]
    assert plan["phase"] == "made" and plan["planning_s"] > 0
    wire0 = plan["wires"][0]
    assert wire0["plan"] == "made" and wire0["period_ms"] == 200.0 and wire0["calibration_version"] is None
    assert wire0["predicted_rms_C"] > 0 and wire0["thermal"]["a2_per_s"] > 0

    # The same run headless (smalab simulate's path, its plan made in-process): the server's plan
    # is made by the same code from the same rig model, trajectory and period, and the loop's run
    # equals the headless run tick by tick for the same seed (as test_api pins for `paper`), with
    # the instrument's width clamp (a tick under its 0.9 duty limit: 178 ms of 200, the plan made
    # within it): the figure agrees to float rounding, 1e-9 relative. Without the clamp (smalab
    # simulate's default) the rise from the room is faster: 0.205 against 0.212 °C here.
    setup = RunSetup(seed=7, controller="planned", max_width_ms=MAX_WIDTH_MS)
    headless = run([sample(parse_json(SHORT), setup.limits())], setup).metrics[0]
    served = done["metrics"][0]
    assert served["rms_temperature_error_C"] == pytest.approx(headless.rms_temperature_error_C, rel=1e-9)

    with h5py.File(Path(server.storage) / "runs" / f"run-{created['id']:06d}.h5", "r") as f:
        assert f.attrs["controller"] == "planned"
        stored = json.loads(f.attrs["plan"])
        assert stored["wires"][0]["predicted_rms_C"] == pytest.approx(wire0["predicted_rms_C"])


def test_a_plan_that_cannot_be_made_is_a_422_in_words_with_nothing_started(server: Server) -> None:
    before = server.http.get("/api/runs").json()["count"]
    long = server.upload(TOO_LONG)
    r = server.http.post("/api/runs", json={"trajectory_id": long["id"], "controller": "planned"})
    assert r.status_code == 422, r.text
    assert "300 s" in r.json()["detail"] and "400 s" in r.json()["detail"]
    r = server.http.post(
        "/api/runs", json={"wires": [{"wire": 0, "trajectory_id": long["id"], "controller": "planned"}]}
    )
    assert r.status_code == 422 and "planned controller plans trajectories up to" in r.json()["detail"]
    r = server.http.post("/api/runs", json={"trajectory_id": long["id"], "controller": "plannned"})
    assert r.status_code == 422
    assert server.http.get("/api/runs").json()["count"] == before
    assert server.http.get("/api/health").json()["run_id"] is None


def test_steps_with_planned_are_left_to_the_model_controller_as_headless(server: Server) -> None:
    spec = {"kind": "steps", "steps": [{"T_C": 40, "hold_s": 15}]}
    steps = server.upload(spec)
    created = server.start_run(steps["id"], controller="planned", seed=3)
    assert created["state"] in ("running", "queued")  # no plan to make: no planning phase
    done = server.wait_run(created["id"], timeout_s=120)
    assert done["state"] == "complete" and done["plan"] is None
    setup = RunSetup(seed=3, controller="planned", max_width_ms=MAX_WIDTH_MS)
    headless = run([sample(parse_json(spec), setup.limits())], setup).metrics[0]
    assert done["metrics"][0]["rms_temperature_error_C"] == pytest.approx(
        headless.rms_temperature_error_C, rel=1e-9
    )


@pytest.mark.parametrize("how", ["estop", "stop"])
def test_an_estop_or_stop_while_planning_leaves_nothing_running(server: Server, how: str) -> None:
    traj = server.upload(LONG)
    created = server.start_run(traj["id"], controller="planned")
    wait_state(server, created["id"], ("planning",))
    end = time.monotonic() + 30  # the worker process starts a moment after the run turns planning
    while not planning_workers(server) and time.monotonic() < end:
        time.sleep(0.05)
    assert planning_workers(server), "no planning worker"
    if how == "estop":
        assert server.http.post("/api/estop").status_code == 200
    else:
        assert server.http.post(f"/api/runs/{created['id']}/stop").status_code == 200
    ended = wait_state(server, created["id"], ("stopped",), timeout_s=30)
    assert "heating plan was being made" in ended["reason"] and ended["started_s"] is None
    assert ended["plan"]["phase"] == "given up", ended["plan"]  # not still "planning"
    h = server.wait_for(lambda h: h["run_id"] is None, timeout_s=30)
    assert h["run_id"] is None
    end = time.monotonic() + 30
    while planning_workers(server) and time.monotonic() < end:
        time.sleep(0.1)
    assert not planning_workers(server)  # the worker ended with the plan: no CPU left spent on it
    assert not Path(ended.get("path", "/nonexistent")).exists()
    # The planner is free again: a joint plan preview would not get the "another plan" 503 from it.
    server.http.post("/api/reset")
    server.wait_for(lambda h: not h["safety"]["tripped"], timeout_s=30)
    runs = server.http.get("/api/runs").json()["data"]
    assert all(r["state"] not in ("planning", "running") for r in runs)


def test_the_planned_controllers_own_gains_are_refused_live_in_words(server: Server) -> None:
    before = server.http.get("/api/gains").json()
    r = server.http.patch("/api/gains", json={"planned": {"feedback_gain": 0.5}})
    assert r.status_code == 422
    assert "fixed for a run" in r.text and "model gains" in r.text
    assert server.http.get("/api/gains").json() == before  # nothing changed


def test_a_killed_server_leaves_no_planning_worker(tmp_path: Path) -> None:
    """A SIGKILLed server cannot terminate its planner's worker: the worker ends itself when its
    parent is gone (it planned on, orphaned, for minutes of CPU before)."""
    with Server(tmp_path / "data", speed=20.0) as srv:
        traj = srv.upload(LONG)
        created = srv.start_run(traj["id"], controller="planned")
        wait_state(srv, created["id"], ("planning",))
        end = time.monotonic() + 30
        while not planning_workers(srv) and time.monotonic() < end:
            time.sleep(0.05)
        workers = planning_workers(srv)
        assert workers, "no planning worker"
        srv.kill()
        _, alive = psutil.wait_procs(workers, timeout=30)  # it looks for its parent every 0.5 s
        for p in alive:  # not left running when the test fails
            p.kill()
        assert not alive, f"planning worker(s) {[p.pid for p in alive]} outlived the killed server"
