"""End to end with no board attached: the board emulator on a pseudo-terminal,
`smalab serve --rig serial --device /dev/pts/N`, real HTTP. A run completes;
a board that vanishes or freezes mid-run turns the outputs off with a clear
fault and the run's data kept; a link that corrupts frames still runs."""

from __future__ import annotations

import csv
import io
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from tests.server import Server


@contextmanager
def emulator(*args: str) -> Iterator[tuple[subprocess.Popen[str], str]]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "smalab.hardware.emulator", *args], stdout=subprocess.PIPE, text=True
    )
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        assert line.startswith("device /dev/"), line
        yield proc, line.split()[1]
    finally:
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGCONT)
            proc.terminate()
            proc.wait(10)
        if proc.stdout is not None:
            proc.stdout.close()


def serial_server(storage: Path, device: str) -> Server:
    return Server(storage, speed=None, args=("--rig", "serial", "--device", device))


def rows(server: Server, rid: int) -> list[dict[str, str]]:
    r = server.http.get(f"/api/runs/{rid}/data.csv")
    assert r.status_code == 200, r.text
    return list(csv.DictReader(io.StringIO(r.text)))


def test_a_run_on_the_emulated_board_completes(tmp_path: Path) -> None:
    with emulator("--channels", "1") as (_, dev), serial_server(tmp_path, dev) as server:
        h = server.http.get("/api/health").json()
        assert h["driver"] == "serial" and h["status"] == "ok" and not h["safety"]["tripped"]
        rig = server.http.get("/api/rig").json()
        assert (rig["driver"], rig["device"], rig["dry_run"]) == ("serial", dev, False)
        traj = server.upload({"kind": "steps", "steps": [{"T_C": 35, "hold_s": 4}]})
        run = server.start_run(traj["id"], controller="model")
        done = server.wait_run(run["id"], timeout_s=30)
        assert done["state"] == "complete", done
        table = rows(server, run["id"])
        assert len(table) >= 1900  # 4 s at 500 Hz, every tick kept
        T = [float(r["T_meas_C"]) for r in table]
        assert max(T) > 28.0  # the emulated wire heated through the board's outputs
        assert all(r["T_true_C"] in ("", "nan") for r in table)  # no truth on hardware


def test_a_board_that_vanishes_mid_run_trips_and_keeps_the_data(tmp_path: Path) -> None:
    with emulator("--channels", "1") as (proc, dev), serial_server(tmp_path, dev) as server:
        traj = server.upload({"kind": "steps", "steps": [{"T_C": 40, "hold_s": 60}]})
        run = server.start_run(traj["id"])
        time.sleep(3.0)
        proc.kill()
        proc.wait(5)
        t_kill = time.monotonic()
        done = server.wait_run(run["id"], timeout_s=10)
        assert time.monotonic() - t_kill < 2.0
        assert done["state"] == "tripped"
        assert "lost contact with the board" in done["reason"]
        h = server.http.get("/api/health").json()
        assert h["safety"]["tripped"] and h["status"] == "ok"  # the instrument itself carries on
        assert not any(h["latest"]["switch"]), h["latest"]
        table = rows(server, run["id"])
        assert len(table) > 1000  # the 3 s before the board went are all there
        assert float(table[-1]["t_s"]) - float(table[0]["t_s"]) > 2.9  # up to the moment it went
        # reset cannot bring back a board that is gone: it trips again, in words
        server.http.post("/api/reset")
        h = server.wait_for(lambda h: h["safety"]["tripped"], timeout_s=5)
        assert "lost contact" in h["safety"]["reason"]


def test_a_frozen_board_times_out_and_a_reset_recovers(tmp_path: Path) -> None:
    with emulator("--channels", "1") as (proc, dev), serial_server(tmp_path, dev) as server:
        traj = server.upload({"kind": "steps", "steps": [{"T_C": 40, "hold_s": 60}]})
        run = server.start_run(traj["id"])
        time.sleep(2.0)
        os.kill(proc.pid, signal.SIGSTOP)
        done = server.wait_run(run["id"], timeout_s=10)
        assert done["state"] == "tripped" and "lost contact" in done["reason"]
        os.kill(proc.pid, signal.SIGCONT)
        time.sleep(0.5)
        r = server.http.post("/api/reset")
        assert r.status_code == 200, r.text
        server.wait_for(lambda h: not h["safety"]["tripped"], timeout_s=5)
        time.sleep(1.0)  # and it stays reset: the board answers again
        assert not server.http.get("/api/health").json()["safety"]["tripped"]


def test_a_link_that_corrupts_frames_still_runs(tmp_path: Path) -> None:
    corrupting = emulator("--channels", "1", "--corrupt-every", "5")
    with corrupting as (_, dev), serial_server(tmp_path, dev) as server:
        traj = server.upload({"kind": "steps", "steps": [{"T_C": 28, "hold_s": 3}]})
        run = server.start_run(traj["id"])
        done = server.wait_run(run["id"], timeout_s=30)
        assert done["state"] == "complete", done


def test_serve_without_a_board_fails_in_words(tmp_path: Path) -> None:
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "smalab.backend.cli",
            "serve",
            "--rig",
            "serial",
            "--device",
            "/dev/does-not-exist",
        ],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=tmp_path,
    )
    assert r.returncode != 0
    assert "/dev/does-not-exist" in r.stderr + r.stdout
