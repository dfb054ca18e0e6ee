"""docker-compose.yml's optional `dask` profile: a scheduler and workers from the backend's image."""

from __future__ import annotations

import yaml

from tests.compose.test_compose import compose


def test_the_dask_profile_adds_a_scheduler_and_workers() -> None:
    p = compose("--profile", "dask", "config", token="x" * 24)
    assert p.returncode == 0, p.stderr
    services = yaml.safe_load(p.stdout)["services"]
    assert {"backend", "dask-scheduler", "dask-worker"} <= set(services)
    # Off unless asked for: only the dask services carry the profile.
    assert "profiles" not in services["backend"]
    assert services["dask-scheduler"]["profiles"] == services["dask-worker"]["profiles"] == ["dask"]
    assert services["dask-scheduler"]["image"] == services["dask-worker"]["image"] == "smalab-backend"
    assert "tcp://dask-scheduler:8786" in services["dask-worker"]["command"]
    assert any("8786" in str(port) for port in services["dask-scheduler"]["ports"])
