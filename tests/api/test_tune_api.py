"""Autotuning through a real server: POST /api/tune is a job with progress whose result
is a gains preset with provenance; bad requests are refused with a 4xx and change nothing."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

from tests.server import Server

ROOT = Path(__file__).resolve().parents[2]
POLY6 = json.loads((ROOT / "examples" / "poly6_heating.json").read_text())
STEPS = json.loads((ROOT / "examples" / "steps_paper.json").read_text())


def wait_tune(server: Server, jid: int, timeout_s: float = 240.0) -> tuple[dict[str, Any], list[float]]:
    end = time.monotonic() + timeout_s
    seen: list[float] = []
    while time.monotonic() < end:
        job = server.http.get(f"/api/tune/jobs/{jid}").json()
        seen.append(job["progress"])
        if job["state"] not in ("queued", "running"):
            return dict(job), seen
        time.sleep(0.25)
    raise TimeoutError(f"tuning job {jid} did not finish")


def test_a_tuning_job_reports_progress_and_saves_a_preset(tmp_path: Path) -> None:
    with Server(tmp_path / "data") as server:
        tid = server.upload(POLY6)["id"]
        before = server.http.get("/api/gains").json()
        r = server.http.post(
            "/api/tune",
            json={"trajectory_ids": [tid], "holdout": [STEPS], "budget": 16, "robust": 2, "seed": 1},
        )
        assert r.status_code == 202, r.text
        job = r.json()
        assert job["state"] in ("queued", "running") and job["budget"] == 16
        # One at a time.
        again = server.http.post("/api/tune", json={"trajectory_ids": [tid], "budget": 16})
        assert again.status_code == 409, again.text
        job, seen = wait_tune(server, job["id"])
        assert job["state"] == "done", job
        assert job["progress"] == 1.0 and job["evaluations"] >= 16 and job["eta_s"] == 0.0
        assert seen == sorted(seen)
        bests = [b for _, b in job["best_so_far"]]
        assert bests and bests == sorted(bests, reverse=True)
        res = job["result"]
        assert res["objective_found"] <= res["objective_current"] + 1e-12
        assert res["found"]["worst_C"] >= res["found"]["median_C"] > 0
        assert res["holdout_found"] is not None and res["current_gains"]["kp"] == before["paper"]["kp"]
        prov = res["provenance"]
        assert prov["budget"] == 16 and prov["robust"] == 2 and prov["seed"] == 1
        assert prov["calibration_version"] is None and "default" in prov["uncertainty"]
        # The job list (what a reloaded panel shows): this job, as GET /api/tune/jobs/{id} has it.
        listed = server.http.get("/api/tune/jobs", params={"limit": 1})
        assert listed.status_code == 200 and listed.json() == [job], listed.text
        for bad in (0, 51, "x"):
            assert server.http.get("/api/tune/jobs", params={"limit": bad}).status_code == 422
        presets = server.http.get("/api/tune/presets").json()
        assert [p["name"] for p in presets] == [job["preset"]]
        preset = server.http.get(f"/api/tune/presets/{job['preset']}").json()
        assert preset["gains"] == res["gains"] and preset["provenance"]["objective"] == "rms"
        # Nothing applied by the search itself: the gains in force are unchanged.
        assert server.http.get("/api/gains").json() == before
        # Apply the preset live through the gains endpoint.
        search = {k: preset["gains"][k] for k in ("kp", "kd", "ki_coeff", "kt")}
        r = server.http.patch("/api/gains", json={"paper": search})
        assert r.status_code == 200, r.text


def test_bad_tuning_requests_are_refused_and_start_nothing(tmp_path: Path) -> None:
    with Server(tmp_path / "data") as server:
        for body, code in (
            ({}, 422),
            ({"trajectories": [POLY6], "budget": 0}, 422),
            ({"trajectories": [POLY6], "objective": "fast"}, 422),
            ({"trajectories": [POLY6], "budget": True}, 422),  # never coerced to 1
            ({"trajectory_ids": [True]}, 422),
            ({"trajectories": [{"kind": "steps", "steps": [{"T_C": 30, "hold_s": 100_000}]}]}, 422),
            ({"trajectory_ids": [999]}, 404),
            ({"trajectories": [{"kind": "open_loop", "width_ms": 50, "duration_s": 10}]}, 422),
            ({"trajectories": [dict(POLY6, coefficients=[300.0])]}, 422),
        ):
            r = server.http.post("/api/tune", json=body)
            assert r.status_code == code, (body, r.text)
            assert "detail" in r.json()
        assert server.http.get("/api/tune/jobs/1").status_code == 404
        assert server.http.get("/api/tune/jobs").json() == []
        assert server.http.get("/api/tune/presets").json() == []
        assert server.http.get("/api/tune/presets/nope").status_code == 404


def test_a_tuning_job_on_a_dask_cluster_equals_the_local_one(tmp_path: Path) -> None:
    """The server given SMALAB_DASK_SCHEDULER sends the search's batches to that cluster
    (a real LocalCluster of two worker processes); the result equals a local server's."""
    from distributed import LocalCluster

    body = {"trajectories": [POLY6], "budget": 16, "robust": 2, "seed": 3}
    results = {}
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        for where, env in (("dask", {"SMALAB_DASK_SCHEDULER": cluster.scheduler_address}), ("local", {})):
            with Server(tmp_path / where, **env) as server:
                r = server.http.post("/api/tune", json=body)
                assert r.status_code == 202, r.text
                job, _ = wait_tune(server, r.json()["id"])
                assert job["state"] == "done", job
                results[where] = job["result"]
    assert results["dask"]["provenance"]["runner"].startswith("dask, scheduler tcp://")
    assert results["local"]["provenance"]["runner"].startswith("local")
    for key in ("gains", "found", "current", "objective_found"):
        assert results["dask"][key] == results["local"][key], key


def test_a_tuning_job_with_an_unreachable_cluster_fails_in_words(tmp_path: Path) -> None:
    with Server(tmp_path / "data", SMALAB_DASK_SCHEDULER="tcp://127.0.0.1:9") as server:
        r = server.http.post("/api/tune", json={"trajectories": [POLY6], "budget": 16})
        assert r.status_code == 202, r.text
        job, _ = wait_tune(server, r.json()["id"], timeout_s=120)
        assert job["state"] == "failed" and "cannot reach the Dask scheduler" in job["error"], job
        # A second (the first has ended): the list is newest first.
        r = server.http.post("/api/tune", json={"trajectories": [POLY6], "budget": 16})
        assert r.status_code == 202, r.text
        second, _ = wait_tune(server, r.json()["id"], timeout_s=120)
        assert [j["id"] for j in server.http.get("/api/tune/jobs").json()] == [second["id"], job["id"]]


def test_a_stop_before_any_candidate_saves_no_preset(tmp_path: Path) -> None:
    """Stopped inside the first generation (38,400 runs), the "found" gains are the current
    ones: no preset is saved under a tuned name."""
    with Server(tmp_path / "data") as server:
        body = {"trajectories": [POLY6] * 20, "budget": 20000, "robust": 32}
        r = server.http.post("/api/tune", json=body)
        assert r.status_code == 202, r.text
        jid = r.json()["id"]
        assert server.http.post(f"/api/tune/jobs/{jid}/stop").status_code == 200
        job, _ = wait_tune(server, jid, timeout_s=120)
        assert job["state"] == "stopped" and job["evaluations"] == 0, job
        assert job["preset"] is None and "no preset saved" in job["error"], job
        assert server.http.get("/api/tune/presets").json() == []
