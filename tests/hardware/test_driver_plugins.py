"""Drivers by entry-point name (smalab.hardware.registry): the built-in ones registered
as pyproject says, an unknown name refused with the installed ones listed, and a lab's
own driver, a package outside SMA Lab (tests/hardware/demo_driver), installed with pip
and run: `smalab serve --rig demo.toml`, a run over real HTTP."""

from __future__ import annotations

import csv
import io
import os
import shutil
import subprocess
import sys
import tomllib
from collections.abc import Iterator
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

import pytest

from smalab.backend.rigfile import RigFileError, load_rig_file
from smalab.hardware import registry
from tests.server import Server

ROOT = Path(__file__).resolve().parents[2]
DEMO = Path(__file__).resolve().parent / "demo_driver"
STARTUP_TIMEOUT_S = 240.0  # a loaded 2-core machine has taken half a minute to import the backend


def test_the_built_in_drivers_register_as_pyproject_says() -> None:
    with (ROOT / "pyproject.toml").open("rb") as f:
        declared = tomllib.load(f)["project"]["entry-points"][registry.GROUP]
    assert declared == dict(registry.BUILT_IN)
    # and the install's own metadata (scripts/setup) carries them: no fallback needed
    assert {ep.name: ep.value for ep in entry_points(group=registry.GROUP)} == declared
    for name in declared:
        assert callable(registry.factory(name))


def test_an_unknown_driver_is_refused_with_the_installed_ones(tmp_path: Path) -> None:
    rig = tmp_path / "x.toml"
    rig.write_text('name = "x"\ndriver = "nidaq"\n')
    with pytest.raises(RigFileError) as err:
        load_rig_file(rig)
    msg = str(err.value)
    assert f"{rig} line 2, driver: " in msg
    assert 'no driver "nidaq" is installed; installed drivers: s626, serial, sim' in msg
    assert "smalab.drivers" in msg


def test_a_built_in_driver_refuses_driver_options(tmp_path: Path) -> None:
    rig = tmp_path / "x.toml"
    rig.write_text('driver = "sim"\n[driver_options]\nx = 1\n')
    with pytest.raises(RigFileError, match=r"\[driver_options\] is for a lab's own driver"):
        load_rig_file(rig)


@pytest.fixture(scope="module")
def demo_installed(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, str]]:
    """The demo driver package installed by pip into a folder of its own, on PYTHONPATH
    for the servers the tests start (the test venv itself is left as it was)."""
    target = tmp_path_factory.mktemp("site")
    src = tmp_path_factory.mktemp("src") / "demo_driver"  # pip builds in the source folder: a copy
    shutil.copytree(DEMO, src, ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__"))
    p = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--target", str(target), str(src)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 0, p.stderr
    assert (target / "smalab_demo_driver-0.1.0.dist-info" / "entry_points.txt").exists()
    yield {"PYTHONPATH": os.pathsep.join([str(target), *filter(None, [os.environ.get("PYTHONPATH")])])}


# The loop's stall trip (docs/realtime.md): a tick later than the rig's watchdog_ms trips a real
# driver's rig, 50 ms by default. The demo driver is one (real time, no simulated clock), and on
# this shared 2-core machine the loop cannot be promised 50 ms: other engineers' real-time loops,
# emulators and QEMU share the cores, and the kernel throttles SCHED_FIFO tasks to 950 ms of each
# 1000 ms (sched_rt_runtime_us), a hold of up to 50 ms; without SCHED_FIFO a busy core's scheduler
# can hold it longer. Measured with one core busy at load 9-11: ticks up to 26.7 ms late in 8 runs
# that passed; the one seen failing ended "tripped". What this test checks is an outside driver
# running a trajectory, not the stall trip (tests/unit/test_loop_pacing.py does): 500 ms, as the serial
# tests give their comms.
STALL_SLACK_MS = 500


def _demo_rig(folder: Path, options: str = "") -> Path:
    rig = folder / "demo.toml"
    rig.write_text(
        'name = "a lab\'s own board"\ndriver = "demo"\nsupply_current_A = 2.0\n'
        f"[limits]\nwatchdog_ms = {STALL_SLACK_MS}\n"
        f'[driver_options]\ndevice = "demo0"\nambient_C = 22.0\nheat_C_per_s = 5.0\n{options}'
    )
    return rig


def _serve(storage: Path, rig: Path, env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "smalab.backend.cli", "serve", "--port", "0", "--storage", str(storage)]
        + ["--rig", str(rig)],
        env={**os.environ, **env},
        capture_output=True,
        text=True,
        timeout=STARTUP_TIMEOUT_S,
    )


def test_the_installed_driver_is_listed(demo_installed: dict[str, str]) -> None:
    code = "from smalab.hardware import registry; print(','.join(registry.installed()))"
    p = subprocess.run(
        [sys.executable, "-c", code], env={**os.environ, **demo_installed}, capture_output=True, text=True
    )
    assert p.returncode == 0, p.stderr
    assert p.stdout.split() == ["demo,s626,serial,sim"]


def test_a_rig_on_an_outside_driver_runs_a_trajectory(tmp_path: Path, demo_installed: dict[str, str]) -> None:
    rig = _demo_rig(tmp_path)
    server = Server(tmp_path / "data", speed=None, args=("--rig", str(rig)), **demo_installed)
    try:
        server.start(wait=False)
        h = server.wait_healthy(timeout_s=STARTUP_TIMEOUT_S)
        assert (h["driver"], h["rig"], h["driver_error"]) == ("demo", "a lab's own board", None), h
        assert h["loop"]["sim_clock"] is None  # a real driver: real time, no simulated clock
        assert server.http.get("/api/rig").json()["device"] == "demo0"
        traj = server.upload({"kind": "steps", "steps": [{"T_C": 30, "hold_s": 12}]})
        run = server.start_run(traj["id"], controller="model")
        done = server.wait_run(run["id"], timeout_s=120)
        assert done["state"] == "complete", _why_not(server, done)
        r = server.http.get(f"/api/runs/{run['id']}/data.csv")
        assert r.status_code == 200, r.text
        table = list(csv.DictReader(io.StringIO(r.text)))
        assert len(table) >= 0.95 * 12 * 500  # 12 s at 500 Hz, every tick kept
        # The demo wire was heated from 22 °C to its 30 °C step (in about 5 s) by the model
        # controller through the outside driver: over the last 3 s the mean error is small (°C).
        last = [row for row in table if 9.0 <= float(row["t_traj_s"]) < 12.0]
        assert len(last) > 1000
        mean_err = sum(abs(float(row["T_meas_C"]) - 30.0) for row in last) / len(last)
        assert mean_err < 1.0, mean_err
    finally:
        server.stop()


def _why_not(server: Server, run: dict[str, Any]) -> str:
    """A run that did not complete: its state and reason, its events (trips, ends) and the loop's
    lateness, whole (a failure's message must say the trip's cause, not be cut off)."""
    events = server.http.get(f"/api/runs/{run['id']}/events").json().get("data", [])
    health = server.http.get("/api/health").json()
    said = [
        {k: e.get(k) for k in ("kind", "run_t_s", "reason", "state") if e.get(k) is not None}
        for e in events
        if e.get("kind") not in ("gains_applied", "gains_changed")
    ]
    loop = {k: health.get("loop", {}).get(k) for k in ("lateness_us", "late_ticks", "realtime")}
    return f"run {run['id']} {run['state']}: {run.get('reason')!r}; events {said}; loop {loop}"


def test_an_outside_drivers_bad_option_is_refused_at_start(
    tmp_path: Path, demo_installed: dict[str, str]
) -> None:
    rig = _demo_rig(tmp_path, "a2_per_s = -1\n")
    p = _serve(tmp_path / "data", rig, demo_installed)
    assert p.returncode != 0
    assert f"{rig}: a2_per_s must be > 0 /s, got -1.0" in p.stderr + p.stdout


def test_an_unknown_driver_lists_the_outside_one_too(tmp_path: Path, demo_installed: dict[str, str]) -> None:
    rig = tmp_path / "x.toml"
    rig.write_text('driver = "labjack"\n')
    p = _serve(tmp_path / "data", rig, demo_installed)
    assert p.returncode != 0
    listed = 'no driver "labjack" is installed; installed drivers: demo, s626, serial, sim'
    assert listed in p.stderr + p.stdout
