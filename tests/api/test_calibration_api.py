"""Calibration through a real server: the thermal identification job recovers a
simulated rig whose room and heat loss differ from the model, becomes the
active (versioned) calibration, is used and recorded by the runs after it and
survives a restart; the constitutive fit picks the law the wire follows; the
telemetry senses a known load. Bad plans change nothing."""

from __future__ import annotations

import csv
import io
import json
import time
from pathlib import Path
from typing import Any

import h5py
import pytest

from smalab.backend.api.schemas.calibration import (
    ConstitutiveFitPublic,
    PlannedSegmentPublic,
    ThermalFitPublic,
)
from tests.server import Server, telemetry

WARM = """
name = "warm room"
driver = "sim"
ambient_C = 22.0
[[wires]]
channel = 0
[sim]
ambient_C = 30.0
thermal = { a2_per_s = 0.06 }
"""
PLAN = {"widths_ms": [4, 12, 30, 60, 110, 160], "hold_s": 60, "cool_s": 60}


def wait_job(server: Server, rid: int, timeout_s: float = 90.0) -> dict[str, Any]:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        job = server.http.get(f"/api/calibration/jobs/{rid}").json()
        if job["state"] not in ("queued", "running", "fitting"):
            return dict(job)
        time.sleep(0.25)
    raise TimeoutError(f"calibration job {rid} did not finish")


@pytest.fixture(scope="module")
def warm(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("warm")
    (folder / "warm.toml").write_text(WARM)
    return folder


def test_thermal_job_recovers_the_rig_and_is_used_by_later_runs(warm: Path) -> None:
    args = ("--rig", str(warm / "warm.toml"))
    with Server(warm / "data", speed=25.0, args=args) as server:
        assert server.http.get("/api/calibration").json()["version"] is None
        r = server.http.post("/api/calibration/thermal", json=PLAN)
        assert r.status_code == 201, r.text
        job = r.json()
        assert len(job["segments"]) == 6 and job["duration_s"] == pytest.approx(10 + 6 * 120)
        job = wait_job(server, job["run_id"])
        assert job["state"] == "done", job
        cal = server.http.get("/api/calibration").json()
        assert cal["version"] == job["version"] == 1 and cal["active"]
        th = cal["thermal"]
        assert th["ambient_C"] == pytest.approx(30.0, abs=0.05)
        assert th["ambient_offset_C"] == pytest.approx(8.0, abs=0.05)
        assert th["params"]["a2_per_s"] == pytest.approx(0.06, rel=0.01)
        assert th["lag_s"] == pytest.approx(0.3, rel=0.1)
        assert th["a1_form"] in ("two_exp", "one_exp")
        assert set(th) == set(ThermalFitPublic.model_fields)  # the record is the typed schema, whole
        assert set(job["segments"][0]) == set(PlannedSegmentPublic.model_fields)
        for name in ("fig9.png", "fig11.png", "fig12.png"):
            png = server.http.get(cal["figures"][name])
            assert png.status_code == 200 and png.content[:8] == b"\x89PNG\r\n\x1a\n"
        # the next run's feed-forward uses it, and says so in the index and in its file
        traj = server.upload({"kind": "steps", "steps": [{"T_C": 40, "hold_s": 20}]})
        run = server.wait_run(server.start_run(traj["id"])["id"])
        assert run["state"] == "complete" and run["calibration_version"] == 1
        h5 = server.http.get(f"/api/runs/{run['id']}/data.h5").content
        with h5py.File(io.BytesIO(h5), "r") as f:
            assert int(f.attrs["calibration_version"]) == 1
            raw = f.attrs["plant"]
            plant = json.loads(raw.decode() if isinstance(raw, bytes) else raw)
            assert plant["ambient_C"] == pytest.approx(30.0, abs=0.05)
            assert plant["thermal"]["a2_per_s"] == pytest.approx(0.06, rel=0.01)
        # the rig file's values again, then back
        assert server.http.put("/api/calibration", json={"version": None}).json()["version"] is None
        run2 = server.wait_run(server.start_run(traj["id"])["id"])
        assert run2["calibration_version"] is None
        assert server.http.put("/api/calibration", json={"version": 1}).status_code == 200
        r = server.http.put("/api/calibration", json={"version": 7})
        assert r.status_code == 404 and "no calibration version 7" in r.json()["detail"]
    with Server(warm / "data", speed=25.0, args=args) as server:  # a restart keeps it
        cal = server.http.get("/api/calibration").json()
        assert cal["version"] == 1 and cal["thermal"]["ambient_C"] == pytest.approx(30.0, abs=0.05)
        assert server.http.get("/api/calibration/versions").json()["count"] == 1


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ({"widths_ms": [0]}, "must be in (0, 178] ms"),
        ({"widths_ms": [190]}, "must be in (0, 178] ms (the widest the duty limit allows)"),
        ({"hold_s": 1}, "greater than or equal to 10"),
        ({"widths_ms": []}, "at least 1 item"),
        ({"cool_s": "long"}, "valid number"),
        ({"plan": 1}, "Extra inputs"),
    ],
)
def test_a_bad_plan_is_refused_in_words_and_changes_nothing(
    tmp_path: Path, body: dict[str, Any], message: str
) -> None:
    with Server(tmp_path, speed=20.0) as server:
        r = server.http.post("/api/calibration/thermal", json=body)
        assert 400 <= r.status_code < 500 and message in r.text, r.text
        assert server.http.get("/api/runs").json()["count"] == 0
        assert server.http.get("/api/trajectories").json()["count"] == 0


def test_a_stopped_job_makes_no_calibration(tmp_path: Path) -> None:
    with Server(tmp_path, speed=20.0) as server:
        job = server.http.post("/api/calibration/thermal", json=PLAN).json()
        time.sleep(1.0)
        stopped = server.http.post(f"/api/calibration/jobs/{job['run_id']}/stop")
        run = server.http.get(f"/api/runs/{job['run_id']}").json()
        assert stopped.status_code == 200, (stopped.text, run["state"], run["reason"])
        job = wait_job(server, job["run_id"], 20)
        assert job["state"] == "stopped" and job["version"] is None
        assert server.http.get("/api/calibration/versions").json()["count"] == 0
        assert server.http.get("/api/calibration/jobs/999").status_code == 404


def test_on_two_wires_only_wire_0_is_heated_and_the_widths_are_whole_ticks(tmp_path: Path) -> None:
    rig = tmp_path / "pair.toml"
    rig.write_text('name = "pair"\ndriver = "sim"\n[[wires]]\nchannel = 0\n[[wires]]\nchannel = 1\n[sim]\n')
    with Server(tmp_path / "data", speed=20.0, args=("--rig", str(rig))) as server:
        r = server.http.post(
            "/api/calibration/thermal", json={"widths_ms": [31, 150], "hold_s": 40, "cool_s": 40}
        )
        assert r.status_code == 201, r.text
        segs = r.json()["segments"]
        assert [s["width_ms"] for s in segs] == [32.0, 150.0]  # whole 2 ms ticks
        assert [s["x_A2"] for s in segs] == pytest.approx([0.64, 3.0])  # from the width applied
        job = wait_job(server, r.json()["run_id"])
        assert job["state"] == "done", job
        table = list(csv.DictReader(io.StringIO(server.http.get(f"/api/runs/{job['run_id']}/data.csv").text)))
        assert any(row["switch"] == "1" for row in table)
        assert all(row["switch_1"] == "0" for row in table)  # the other wire stays off
        th = server.http.get("/api/calibration").json()["thermal"]
        assert th["params"]["a2_per_s"] == pytest.approx(0.047, rel=0.01)  # not halved widths


def test_constitutive_fit_from_a_slow_heating_run(tmp_path: Path) -> None:
    with Server(tmp_path, speed=25.0) as server:
        ramp = {"kind": "table", "t_s": [0, 20, 420, 480], "values": [30, 30, 75, 75]}
        run = server.wait_run(server.start_run(server.upload(ramp)["id"], controller="model")["id"], 60)
        assert run["state"] == "complete", run["reason"]
        r = server.http.post("/api/calibration/constitutive", json={"run_id": run["id"]})
        assert r.status_code == 201, r.text
        con = r.json()["constitutive"]
        assert con["better"] == "tanaka"  # the simulated wire follows Eq. 7
        assert set(con) == set(ConstitutiveFitPublic.model_fields)  # the record is the typed schema, whole
        p = con["tanaka"]["params"]
        assert p["A_s_C"]["value"] == pytest.approx(39.5, abs=0.5)
        assert p["A_f_C"]["value"] == pytest.approx(64.5, abs=1.0)
        assert p["eps_L"]["value"] == pytest.approx(0.0195, rel=0.03)
        assert not p["C_A_MPa_per_C"]["fitted"]  # one stress level: not identifiable, said so
        assert con["cooling"] is None  # the run holds at 75 °C: no cooling branch to fit M_s, M_f, C_M
        assert "fig7.png" in r.json()["figures"]
        # a run that never heated through the transformation is refused in words
        cold = server.wait_run(server.start_run(server.upload({"kind": "steps", "steps": [
            {"T_C": 30, "hold_s": 10}]})["id"])["id"])  # fmt: skip
        r = server.http.post("/api/calibration/constitutive", json={"run_id": cold["id"]})
        assert r.status_code == 422 and "transformation" in r.json()["detail"]


def test_telemetry_senses_a_known_load(tmp_path: Path) -> None:
    rig = tmp_path / "loaded.toml"
    rig.write_text(
        'name = "50 MPa"\ndriver = "sim"\n[[wires]]\nchannel = 0\n[sim]\nload = { sigma_MPa = 50.0 }\n'
    )
    with Server(tmp_path / "data", speed=20.0, args=("--rig", str(rig))) as server:
        traj = server.upload({"kind": "steps", "steps": [{"T_C": 55, "hold_s": 60}]})
        run = server.start_run(traj["id"], controller="model")
        got: list[tuple[float, float]] = []
        with telemetry(server) as ws:
            end = time.monotonic() + 30
            while time.monotonic() < end and len(got) < 500:
                msg = json.loads(ws.recv())
                if msg["type"] != "telemetry":
                    continue
                for T, s, sd, t in zip(
                    msg["T_meas_C"][0],
                    msg["stress_MPa"][0],
                    msg["stress_sd_MPa"][0],
                    msg["t_traj_s"],
                    strict=True,
                ):
                    if s is not None and t is not None and t > 25 and abs(T - 55) < 0.5:
                        got.append((s, sd))
        server.http.post(f"/api/runs/{run['id']}/stop")
        assert len(got) >= 500
        mean = sum(s for s, _ in got) / len(got)
        sd = sum(d for _, d in got) / len(got)
        assert 0.1 < sd < 5.0
        # The simulated wire is one-way (sim/hysteresis.py): it keeps the shape of the PWM
        # ripple's peaks and of the hottest period so far; the sensing inverts there
        # (calibration.heating_branch), followed through the rows before the client came.
        assert 50.0 - 2 * sd < mean < 50.0 + 2 * sd, (mean, sd)
