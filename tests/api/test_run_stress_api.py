"""GET /api/runs/{id}/stress against a real `smalab serve`: a stored run's force sensing, one
row per PWM period and the last tick, as its file holds it (the panel's stress plot of an
opened run); 404 for a run that does not exist."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from smalab.backend.storage import runfile
from tests.server import Server

pytestmark = pytest.mark.timeout(600)


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    with Server(tmp_path_factory.mktemp("stress"), speed=5.0) as srv:
        yield srv


def test_a_stored_runs_stress_is_its_files(server: Server) -> None:
    traj = server.upload({"kind": "steps", "steps": [{"T_C": 45, "hold_s": 10}, {"T_C": 55, "hold_s": 10}]})
    rid = server.start_run(traj["id"])["id"]
    assert server.wait_run(rid, 240)["state"] == "complete"
    r = server.http.get(f"/api/runs/{rid}/stress")
    assert r.status_code == 200, r.text
    got = r.json()
    _, cols, _ = runfile.read(server.storage / "runs" / f"run-{rid:06d}.h5")
    n = len(cols["t_s"])
    per = 100  # 200 ms periods of 2 ms ticks
    rows = sorted({*range(0, n, per), n - 1})
    assert got["t_s"] == pytest.approx(cols["t_s"][rows].tolist())
    want = np.asarray(cols["stress_MPa"])[rows, 0]
    shown = np.array([np.nan if v is None else v for v in got["stress_MPa"][0]])
    assert np.array_equal(np.isfinite(want), np.isfinite(shown))
    assert np.isfinite(shown).any()  # some of it sensed
    assert np.allclose(shown[np.isfinite(shown)], want[np.isfinite(want)])
    assert len(got["stress_sd_MPa"][0]) == len(rows)
    missing = server.http.get("/api/runs/99999/stress")
    assert missing.status_code == 404, missing.text
