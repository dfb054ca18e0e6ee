"""docker-compose.yml, validated by Debian's docker-compose (no Docker engine
runs here, so nothing is built or started)."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import yaml

from smalab.backend.loop.process import FIFO_PRIORITY

ROOT = Path(__file__).resolve().parents[2]


def compose(
    *args: str, token: str | None, env: dict[str, str] | None = None
) -> subprocess.CompletedProcess[str]:
    exe = shutil.which("docker-compose")
    assert exe, "docker-compose is missing: scripts/test installs Debian's package"
    env = {k: v for k, v in os.environ.items() if k not in ("SMALAB_AUTH_TOKEN", "SMALAB_BOARD_DEVICE")} | (
        env or {}
    )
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


def _realtime_ready(service: dict[str, object]) -> None:
    """What the loop asks for (docs/realtime.md): SCHED_FIFO at FIFO_PRIORITY and mlockall."""
    assert "SYS_NICE" in service["cap_add"]  # type: ignore[operator]
    ulimits = service["ulimits"]
    assert isinstance(ulimits, dict)
    assert int(ulimits["rtprio"]) >= FIFO_PRIORITY  # a non-root user's SCHED_FIFO
    assert int(ulimits["memlock"]) == -1  # unlimited: the whole process locked


def test_compose_gives_the_loop_its_real_time_set_up() -> None:
    p = compose("config", token="x" * 24)
    assert p.returncode == 0, p.stderr
    services = yaml.safe_load(p.stdout)["services"]
    _realtime_ready(services["backend"])
    assert "devices" not in services["backend"]  # the simulated rig needs no device


def test_compose_board_profile_passes_the_serial_port_in() -> None:
    p = compose("--profile", "board", "config", token="x" * 24)
    assert p.returncode == 0, p.stderr
    board = yaml.safe_load(p.stdout)["services"]["board"]
    assert board["profiles"] == ["board"]
    assert board["devices"] == ["/dev/ttyACM0:/dev/ttyACM0"]
    assert board["command"][-4:] == ["--rig", "serial", "--device", "/dev/ttyACM0"]
    _realtime_ready(board)
    # the host's port is chosen with SMALAB_BOARD_DEVICE
    env = {"SMALAB_BOARD_DEVICE": "/dev/ttyUSB3"}
    p = compose("--profile", "board", "config", token="x" * 24, env=env)
    assert yaml.safe_load(p.stdout)["services"]["board"]["devices"] == ["/dev/ttyUSB3:/dev/ttyACM0"]


def test_compose_refuses_to_run_without_a_token() -> None:
    p = compose("config", token=None)
    assert p.returncode != 0
    assert "SMALAB_AUTH_TOKEN" in p.stderr


def test_the_dockerfile_installs_the_lock_and_copies_what_exists() -> None:
    """No engine here to build it: its instructions are checked against the tree instead."""
    lines = [ln.strip() for ln in (ROOT / "Dockerfile").read_text().splitlines()]
    froms = [ln.split()[1] for ln in lines if ln.startswith("FROM ")]
    assert froms[0].startswith("node:22"), froms  # a supported Node LTS for the panel's build
    assert froms[-1].startswith("python:3.11"), froms
    for ln in lines:
        if ln.startswith("COPY ") and "--from=" not in ln:
            *sources, _dest = ln.split()[1:]
            for src in sources:
                assert (ROOT / src).exists(), f"Dockerfile: {ln!r}: no {src} in the tree"
    runs = " ".join(ln for ln in lines if ln.startswith("RUN pip install"))
    assert "--require-hashes -r requirements/lock-runtime.txt" in runs  # the pinned dependencies
    assert "--no-deps ." in runs  # the project itself, resolving nothing again
    ignored = (ROOT / ".dockerignore").read_text().split()
    assert {".venv", "frontend/node_modules", "frontend/dist"} <= set(ignored)
