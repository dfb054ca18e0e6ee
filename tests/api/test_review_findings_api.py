"""Review findings against a real `smalab serve`: the emergency stop and reset answer with the
state after the command (not before it); gains are numbers only (no `true` or `"5"` coerced);
a body nested too deeply or not UTF-8 is a 422 on every JSON route, not a bare 400; health
names the storage's and the calibration's state (their faults: tests/api/test_storage_api.py)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from tests.server import Server


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    with Server(tmp_path_factory.mktemp("review"), speed=5.0) as srv:
        yield srv


def test_estop_and_reset_answer_with_the_state_after_the_command(server: Server) -> None:
    for _ in range(5):  # each answer must already show its own command's effect, every time
        stop = server.http.post("/api/estop")
        assert stop.status_code == 200
        safety = stop.json()["safety"]
        assert safety["tripped"] and "emergency stop" in safety["reason"], stop.json()
        assert server.http.get("/api/health").json()["safety"]["tripped"]
        again = server.http.post("/api/estop").json()  # already latched: says so, still tripped
        assert again["safety"]["tripped"] and "already tripped" in again["detail"]
        reset = server.http.post("/api/reset")
        assert reset.status_code == 200
        assert reset.json()["safety"] == {**safety, "tripped": False, "reason": None}, reset.json()
        assert reset.json()["detail"] == "reset done"
    idle = server.http.post("/api/reset").json()  # nothing latched: done at once, nothing changed
    assert idle["safety"]["tripped"] is False


def test_gains_are_numbers_only(server: Server) -> None:
    before = requested(server)
    for body in (
        {"paper": {"kp": True}},
        {"paper": {"kp": "5"}},
        {"paper": {"kd": "1e3"}},
        {"model": {"lead_s": "0.25"}},
        {"model": {"observer_gain": False}},
    ):
        r = server.http.patch("/api/gains", json=body)
        assert r.status_code == 422 and "valid number" in r.json()["detail"], (body, r.text)
    for body in ({"wire": True, "paper": {"kp": 55}}, {"wire": "0", "paper": {"kp": 55}}):
        r = server.http.patch("/api/gains", json=body)  # a wire is an integer, never coerced
        assert r.status_code == 422 and "wire" in r.json()["detail"], (body, r.text)
    runs = server.http.get("/api/runs").json()
    for run in ({"trajectory_id": True}, {"trajectory_id": 1, "seed": True}, {"wires": [{"wire": True}]}):
        r = server.http.post("/api/runs", json=run)  # ids and seeds are integers, never coerced
        assert r.status_code == 422, (run, r.text)
    assert server.http.get("/api/runs").json() == runs  # nothing started or queued
    r = server.http.post("/api/calibration/constitutive", json={"run_id": True})
    assert r.status_code == 422, r.text  # not run 1
    assert requested(server) == before
    r = server.http.patch("/api/gains", json={"paper": {"kp": 56}})  # an integer is a number
    assert r.status_code == 200 and r.json()["paper"]["kp"] == 56.0
    server.http.patch("/api/gains", json={"paper": {"kp": before["paper"]["kp"]}})  # as it was


def requested(server: Server) -> dict[str, dict[str, float]]:
    """The gains requested (the applied ones follow them at the next PWM period)."""
    g = server.http.get("/api/gains").json()
    return {"paper": g["paper"], "model": g["model"]}


def test_a_body_nested_too_deeply_not_utf8_or_with_a_huge_number_is_a_422_everywhere(server: Server) -> None:
    before = requested(server)
    deep = "[" * 100_000
    json_type = {"Content-Type": "application/json"}
    for method, path in (("PATCH", "/api/gains"), ("POST", "/api/runs"), ("PUT", "/api/calibration")):
        r = server.http.request(method, path, content=deep, headers=json_type)
        assert r.status_code == 422 and "nested too deeply" in r.json()["detail"], (path, r.text)
        r = server.http.request(method, path, content=b'{"paper": "\xff\xfe"}', headers=json_type)
        assert r.status_code == 422 and "UTF-8" in r.json()["detail"], (path, r.text)
        r = server.http.request(method, path, content='{"seed": ' + "9" * 5000 + "}", headers=json_type)
        assert r.status_code == 422 and "4300 digits" in r.json()["detail"], (path, r.text)
    huge = '{"kind": "steps", "n": ' + "9" * 5000 + "}"
    r = server.http.post("/api/trajectories", content=huge, headers=json_type)
    assert r.status_code == 422 and "4300 digits" in r.json()["detail"], r.text
    assert requested(server) == before


def test_health_names_the_storage_and_the_calibration_state(server: Server) -> None:
    h = server.http.get("/api/health").json()
    assert h["storage"]["read_only"] is False and h["storage"]["reason"] is None
    assert h["storage"]["free_mb"] > h["storage"]["min_free_mb"]
    assert h["calibration"] == {"version": None, "problem": None}
