"""docker-compose.yml, validated by Debian's docker-compose (no Docker engine
runs here, so nothing is built or started)."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[2]


def compose(*args: str, token: str | None) -> subprocess.CompletedProcess[str]:
    exe = shutil.which("docker-compose")
    assert exe, "docker-compose is missing: scripts/test installs Debian's package"
    env = {k: v for k, v in os.environ.items() if k != "SMALAB_AUTH_TOKEN"}
    if token is not None:
        env["SMALAB_AUTH_TOKEN"] = token
    return subprocess.run([exe, *args], cwd=ROOT, env=env, capture_output=True, text=True, timeout=60)


def test_compose_file_is_valid() -> None:
    p = compose("config", token="x" * 24)
    assert p.returncode == 0, p.stderr
    cfg = yaml.safe_load(p.stdout)
    backend = cfg["services"]["backend"]
    published = {
        str(port.get("target", port)) if isinstance(port, dict) else port for port in backend["ports"]
    }
    assert any("8000" in str(x) for x in published)
    # the 3D view is served through the API's port (/view/): viser's own port is never published
    assert not any("8080" in str(x) for x in published), published
    assert any("/data" in str(v) for v in backend["volumes"])
    assert (ROOT / "Dockerfile").exists()


def test_compose_refuses_to_run_without_a_token() -> None:
    p = compose("config", token=None)
    assert p.returncode != 0
    assert "SMALAB_AUTH_TOKEN" in p.stderr
