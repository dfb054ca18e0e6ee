"""Runs a researcher can cite and reopen, against a real `smalab serve` (issue 15 §1-3):
uuid, ISO start time, versions; metadata at creation, edited during and after a run
(mirrored into the file without rewriting its data), bounded, searched; the file's
NeXus layout and derived columns; data.nc; `smalab.load_run` of a URL; the client
`smalab.client.Lab` end to end."""

from __future__ import annotations

import datetime as dt
import io
import json
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest
import xarray as xr
from nexusformat.nexus import nxload

import smalab
from smalab.backend.storage import runfile
from smalab.client import Lab, LabError
from tests.server import Server, wait_file_metadata

pytestmark = pytest.mark.timeout(900)  # a real server; the machine may be busy

SHORT = {"kind": "steps", "name": "short", "steps": [{"T_C": 45, "hold_s": 6}]}
# 20 s (1 s of wall time at 20x): still running when the client's socket opens, on a busy machine too
STREAMED = {"kind": "steps", "name": "streamed", "steps": [{"T_C": 45, "hold_s": 20}]}
LONG = {"kind": "steps", "name": "long", "steps": [{"T_C": 40, "hold_s": 600}]}  # 30 s wall at 20x
WAIT_S = 240.0


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    folder = tmp_path_factory.mktemp("data") / "data"
    srv = Server(folder, args=("--meta", "operator=Ann", "--tag", "lab"))
    try:
        srv.start(wait=False)
        srv.wait_healthy(timeout_s=300)
        yield srv
    finally:
        srv.stop()


def finished(server: Server, rid: int) -> dict[str, Any]:
    run = server.wait_run(rid, WAIT_S)
    assert run["state"] == "complete", run
    return run


def test_a_run_has_a_uuid_an_iso_start_versions_and_its_metadata(server: Server) -> None:
    traj = server.upload(SHORT)
    run = server.start_run(traj["id"], metadata={"sample": "W3", "load": "150 MPa", "tags": ["ramp"],
                                                 "extra": {"humidity_pct": 41}})  # fmt: skip
    assert run["metadata"] == {
        "operator": "Ann",
        "tags": ["lab", "ramp"],
        "sample": "W3",
        "load": "150 MPa",
        "extra": {"humidity_pct": 41},
    }  # the server's --meta under the run's own
    done = finished(server, run["id"])
    assert len(done["uuid"]) == 36
    start = dt.datetime.fromisoformat(done["start_time"])
    assert start.tzinfo is not None and abs(start.timestamp() - done["started_s"]) < 0.01
    assert {"smalab", "numpy", "scipy", "h5py", "git_commit"} <= set(done["versions"])
    assert done["links"]["nc"] == f"/api/runs/{run['id']}/data.nc"
    r = server.http.get(f"/api/runs/{run['id']}/data.h5")
    with h5py.File(io.BytesIO(r.content), "r") as f:
        assert f.attrs["uuid"] == done["uuid"] and f.attrs["start_time"] == done["start_time"]
        assert json.loads(f.attrs["metadata"]) == done["metadata"]
        assert json.loads(f.attrs["versions"]) == done["versions"]
        wall = f["wall_s"][:]
        assert len(wall) == len(f["tick"]) and np.all(np.diff(wall) >= 0)
        assert abs(wall[0] - done["started_s"]) < 5.0  # the wall clock of the ticks themselves
        for name in runfile.DERIVED:  # written by the finisher before the run reads as complete
            assert f[name].shape == f["T_meas_C"].shape and f[name].attrs["units"]
        assert np.isfinite(f["strain_model"][:]).all()


def test_the_served_file_plots_as_nexus(server: Server, tmp_path: Path) -> None:
    traj = server.upload(SHORT)
    rid = server.start_run(traj["id"])["id"]
    finished(server, rid)
    path = tmp_path / "run.h5"
    path.write_bytes(server.http.get(f"/api/runs/{rid}/data.h5").content)
    data = nxload(str(path)).plottable_data
    assert data.nxpath == "/entry/data" and data.nxsignal.nxname == "T_meas_C"
    assert data.nxsignal.attrs["units"] == "degC" and data.nxaxes[0].nxname == "t_s"


def test_metadata_over_the_bound_or_unknown_is_422_and_creates_nothing(server: Server) -> None:
    traj = server.upload(SHORT)
    before = server.http.get("/api/runs").json()["count"]
    big = server.http.post(
        "/api/runs", json={"trajectory_id": traj["id"], "metadata": {"extra": {"x": "y" * 17000}}}
    )
    assert big.status_code == 422 and "16384 byte limit" in big.json()["detail"], big.text
    typo = server.http.post("/api/runs", json={"trajectory_id": traj["id"], "metadata": {"opertor": "Ann"}})
    assert typo.status_code == 422
    assert server.http.get("/api/runs").json()["count"] == before
    r = server.http.patch("/api/runs/999999", json={"notes": "x"})
    assert r.status_code == 404
    # NaN was stored as null, and a lone surrogate in a free-form key was a 500 (attack review).
    headers = {"Content-Type": "application/json", "X-SMA-Lab": "1"}
    for body, words in (
        (b'{"metadata": {"extra": {"x": NaN}}}', "finite"),
        (b'{"metadata": {"extra": {"\\ud800": "x"}}}', "Unicode"),
    ):
        content = body.replace(b"{", b'{"trajectory_id": %d, ' % traj["id"], 1)
        bad = server.http.post("/api/runs", content=content, headers=headers)
        assert bad.status_code == 422 and words in bad.json()["detail"], bad.text
    assert server.http.get("/api/runs").json()["count"] == before


def dataset_offsets(path: Path) -> dict[str, tuple[int | None, str]]:
    """Where each data set's bytes are and a digest of them: what a metadata edit must not move."""
    import hashlib

    with h5py.File(path, "r") as f:
        return {
            name: (f[name].id.get_offset(), hashlib.sha256(f[name][:].tobytes()).hexdigest())
            for name in (*runfile.PER_TICK, *runfile.PER_WIRE, *runfile.DERIVED)
        }


def test_metadata_edited_during_and_after_a_run_reaches_the_file_not_its_data(server: Server) -> None:
    traj = server.upload(LONG)
    rid = server.start_run(traj["id"], metadata={"sample": "W4"})["id"]
    end = time.monotonic() + 60
    while server.http.get(f"/api/runs/{rid}").json()["state"] != "running" and time.monotonic() < end:
        time.sleep(0.05)
    r = server.http.patch(f"/api/runs/{rid}", json={"notes": "during", "tags": ["during"]})
    assert r.status_code == 200 and r.json()["metadata"]["notes"] == "during", r.text
    assert server.http.get(f"/api/runs/{rid}").json()["state"] == "running"  # edited while it ran
    server.http.post(f"/api/runs/{rid}/stop")
    run = server.wait_run(rid, WAIT_S)
    assert run["state"] == "stopped"
    path = Path(server.storage) / "runs" / f"run-{rid:06d}.h5"
    wait_file_metadata(path, lambda m: m.get("notes") == "during")
    before = dataset_offsets(path)
    r = server.http.patch(f"/api/runs/{rid}", json={"notes": None, "wire_id": "spool 7", "extra": {"k": 1}})
    assert r.status_code == 200, r.text
    meta = r.json()["metadata"]
    assert "notes" not in meta and meta["wire_id"] == "spool 7" and meta["sample"] == "W4"
    wait_file_metadata(path, lambda m: m.get("wire_id") == "spool 7" and "notes" not in m)
    assert dataset_offsets(path) == before  # attributes only: the data sets did not move or change
    assert server.http.get(f"/api/runs/{rid}").json()["metadata"] == meta


def test_runs_are_searched_by_text_and_tag(server: Server) -> None:
    traj = server.upload(SHORT)
    a = server.start_run(traj["id"], metadata={"sample": "Nitinol-A", "tags": ["search-a", "both"]})["id"]
    finished(server, a)
    b = server.start_run(traj["id"], metadata={"notes": "second sample", "tags": ["both"]})["id"]
    finished(server, b)

    def ids(**params: Any) -> list[int]:
        r = server.http.get("/api/runs", params=params)
        assert r.status_code == 200, r.text
        return [run["id"] for run in r.json()["data"]]

    assert ids(tag="both") == [a, b]
    assert ids(tag=["both", "search-a"]) == [a]
    assert ids(q="nitinol-a") == [a]
    assert ids(q="SECOND", tag="both") == [b]
    assert ids(q="no such text") == []
    assert a in ids(tag="lab")  # the server's --tag


def test_data_nc_and_load_run_of_a_url_give_the_same_dataset(server: Server) -> None:
    traj = server.upload(SHORT)
    rid = server.start_run(traj["id"], metadata={"sample": "nc"})["id"]
    run = finished(server, rid)
    r = server.http.get(f"/api/runs/{rid}/data.nc")
    assert r.status_code == 200 and r.headers["content-type"] == "application/x-netcdf"
    nc = xr.open_dataset(io.BytesIO(r.content), engine="h5netcdf")
    ds = smalab.load_run(f"{server.url}/api/runs/{rid}")
    assert dict(nc.sizes) == {"time": ds.sizes["time"], "wire": 1, "event": ds.sizes["event"]}
    assert nc["T_meas_C"].attrs["units"] == "degC" and ds["stress_MPa"].attrs["units"] == "MPa"
    np.testing.assert_array_equal(nc["T_meas_C"].values, ds["T_meas_C"].values)
    assert nc.attrs["uuid"] == run["uuid"] and json.loads(nc.attrs["metadata"])["sample"] == "nc"
    kinds = [json.loads(e)["kind"] for e in nc["events"].values]
    assert kinds[0] == "run_started" and "run_ended" in kinds
    assert server.http.get("/api/runs/999999/data.nc").status_code == 404


def test_the_client_uploads_runs_streams_waits_downloads_and_loads(server: Server, tmp_path: Path) -> None:
    with Lab(server.url) as lab:
        assert lab.health()["status"] == "ok"
        traj = lab.upload_trajectory(STREAMED)
        run = lab.start_run(traj["id"], metadata={"sample": "client"})
        seen: list[dict[str, Any]] = []
        kinds = []
        ticks = 0
        for message in lab.telemetry(run_id=run["id"], timeout_s=60):
            kinds.append(message["type"])
            if message["type"] == "telemetry":
                assert set(message["run_id"]) == {run["id"]}  # only its ticks
                ticks += len(message["tick"])
        assert kinds[0] == "status" and kinds[-1] == "run_event"
        assert ticks > 5000  # 20 s of 2 ms ticks, less what the first batches missed
        done = lab.wait(run["id"], timeout_s=WAIT_S, progress=seen.append)
        assert done["state"] == "complete" and seen and seen[-1]["state"] == "complete"
        for what in ("h5", "csv", "nc"):
            out = lab.download(run["id"], tmp_path / f"run.{what}", what)  # type: ignore[arg-type]
            assert out.stat().st_size > 1000
        assert (tmp_path / "run.csv").read_text().startswith("t_s,t_traj_s,")
        ds = lab.load(run["id"])
        assert ds.sizes["time"] > 1000 and json.loads(ds.attrs["metadata"])["sample"] == "client"
        assert [r["id"] for r in lab.runs(q="client")] == [run["id"]]
        patched = lab.set_metadata(run["id"], {"notes": "from the client"})
        assert patched["metadata"]["notes"] == "from the client"

        long = lab.upload_trajectory(LONG)
        lab.take_control("client test")  # others now watch; this client's changes carry the lease
        try:
            rid = lab.start_run(long["id"])["id"]
            with Lab(server.url) as other, pytest.raises(LabError) as held:  # without the lease
                other.stop(rid)
            assert held.value.status == 423 and "client test" in held.value.detail
            lab.stop(rid)
        finally:
            lab.release_control()
        assert lab.wait(rid, timeout_s=WAIT_S)["state"] == "stopped"
        with pytest.raises(LabError) as refused:
            lab.start_run(long["id"], metadata={"notes": "x" * 20000})
        assert refused.value.status == 422
