"""End to end with no board attached, on two boards: the board emulator
(Python) and the board's firmware itself, cross-compiled for QEMU's
mps2-an500 (Cortex-M7) with the rig in the loop (hardware/firmware/run-qemu).
Each on a pseudo-terminal, `smalab serve --rig serial --device /dev/pts/N`,
real HTTP. A run completes and tracks its steps; a board that vanishes or
freezes mid-run turns the outputs off with a clear fault and the run's data
kept; a link that corrupts frames still runs; a host that goes silent trips
the board's watchdog; a hot plant trips the board's own over-temperature
limit; corrupted frames to the board are dropped and counted."""

from __future__ import annotations

import csv
import io
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import AbstractContextManager, contextmanager
from pathlib import Path

import pytest

from smalab.hardware import protocol as p
from tests.hardware.boards import Board, HostLink, board
from tests.server import Server

# The firmware in QEMU shares two cores with everything else here, and on a
# loaded machine QEMU can go tens of ms without taking the host's bytes: runs
# driven by the instrument give that board more slack (ms). The board's own
# 50 ms watchdog is tested with a host link of the test's own, on the
# firmware's clock (test_host_silence_trips_the_boards_watchdog_within_50_ms).
STARTUP_TIMEOUT_S = 180.0
# Each test starts a board and a server and runs for tens of seconds; on a
# loaded machine that outlasts the suite's 120 s default.
pytestmark = pytest.mark.timeout(480)
QEMU_SLACK = {"watchdog_ms": 250, "comms_timeout_ms": 500}
# The Python emulator is an ordinary process too: at load 7-10 on 2 cores its SAMPLEs were
# measured up to 172 ms apart, past the 100 ms default (docs/hardware.md, "Realtime"); a
# board's are paced by its own clock. Its runs get comms slack; the loop's 50 ms stays.
EMULATOR_COMMS_MS = 500


def rig_file(storage: Path, device: str, backend: str, board_trip_C: float = 95.0) -> Path:
    limits = f"watchdog_ms = {QEMU_SLACK['watchdog_ms']}\n" if backend == "qemu" else ""
    comms_ms = QEMU_SLACK["comms_timeout_ms"] if backend == "qemu" else EMULATOR_COMMS_MS
    comms = f"comms_timeout_ms = {comms_ms}\n"
    path = storage / f"{backend}-board.toml"
    path.write_text(
        f'driver = "serial"\n[limits]\n{limits}'
        f'[serial]\ndevice = "{device}"\nboard_trip_C = {board_trip_C}\n{comms}'
    )
    return path


@contextmanager
def started(server: Server) -> Iterator[Server]:
    """The server up, with time for a slow start: on a loaded 2-core machine
    importing the backend alone has taken half a minute."""
    try:
        server.start(wait=False)
        server.wait_healthy(timeout_s=STARTUP_TIMEOUT_S)
        yield server
    finally:
        server.stop()


def serial_server(storage: Path, b: Board) -> AbstractContextManager[Server]:
    rig = rig_file(storage, b.device, b.backend)
    return started(Server(storage, speed=None, args=("--rig", str(rig))))


def assert_the_link_kept_up(b: Board) -> None:
    """QEMU: the firmware's own counts say no byte was lost either way."""
    if b.backend != "qemu":
        return
    stats = b.last_stats()
    assert stats["rx_overflows"] == 0 and stats["tx_dropped"] == 0, stats


def rows(server: Server, rid: int) -> list[dict[str, str]]:
    r = server.http.get(f"/api/runs/{rid}/data.csv")
    assert r.status_code == 200, r.text
    return list(csv.DictReader(io.StringIO(r.text)))


def test_a_run_on_the_board_completes_and_tracks_its_steps(tmp_path: Path, backend: str) -> None:
    with board(backend, tmp_path, "--channels", "1") as b, serial_server(tmp_path, b) as server:
        h = server.http.get("/api/health").json()
        assert h["driver"] == "serial" and h["status"] == "ok" and not h["safety"]["tripped"], h
        rig = server.http.get("/api/rig").json()
        assert (rig["driver"], rig["device"], rig["dry_run"]) == ("serial", b.device, False)
        steps = [{"T_C": 30, "hold_s": 8}, {"T_C": 33, "hold_s": 6}]
        traj = server.upload({"kind": "steps", "steps": steps})
        run = server.start_run(traj["id"], controller="model")
        done = server.wait_run(run["id"], timeout_s=60)
        assert done["state"] == "complete", done["reason"]
        table = rows(server, run["id"])
        assert len(table) >= 0.95 * 14 * 500  # 14 s at 500 Hz, every tick kept
        assert all(r["T_true_C"] in ("", "nan") for r in table)  # no truth on hardware
        # It tracks each step: over the last 2 s of each hold, the mean error is
        # small (°C). Both boards run the paper's plant; the controller is the host's.
        for T_ref, t_end in ((30.0, 8.0), (33.0, 14.0)):
            last = [r for r in table if t_end - 2.0 <= float(r["t_traj_s"]) < t_end]
            assert len(last) > 500, (T_ref, len(last))
            mean_err = sum(abs(float(r["T_meas_C"]) - T_ref) for r in last) / len(last)
            assert mean_err < 0.5, (T_ref, mean_err)
        assert_the_link_kept_up(b)


def test_a_stalled_loop_on_a_real_driver_trips_and_latches(tmp_path: Path) -> None:
    # The test-only stall blocks the loop for 120 ms, past its 50 ms limit: with a
    # board (here its emulator) the outputs were held that long, so it trips
    # (the sim slows its clock instead: tests/api/test_api.py).
    with board("emulator", tmp_path, "--channels", "1") as b, serial_server(tmp_path, b) as server:
        traj = server.upload({"kind": "steps", "steps": [{"T_C": 40, "hold_s": 60}]})
        run = server.start_run(traj["id"])
        h = server.wait_for(lambda h: h["run_id"] == run["id"])
        assert h["loop"]["sim_clock"] is None
        assert server.http.post("/api/test/stall", json={"ms": 120}).status_code == 200
        h = server.wait_for(lambda h: h["safety"]["tripped"], timeout_s=30)
        assert "stalled" in h["safety"]["reason"] or "watchdog" in h["safety"]["reason"]
        assert server.wait_run(run["id"])["state"] == "tripped"


def test_a_board_that_vanishes_mid_run_trips_and_keeps_the_data(tmp_path: Path, backend: str) -> None:
    with board(backend, tmp_path, "--channels", "1") as b, serial_server(tmp_path, b) as server:
        proc = b.proc  # QEMU itself for the firmware: run-qemu execs it
        traj = server.upload({"kind": "steps", "steps": [{"T_C": 40, "hold_s": 60}]})
        if server.http.get("/api/health").json()["safety"]["tripped"]:
            # Once, on an idle machine, the emulator's link tripped "lost contact" before any run
            # (not found yet; in the stop's note). This test is about a board lost mid-run.
            server.http.post("/api/reset")
            server.wait_for(lambda h: not h["safety"]["tripped"], timeout_s=10)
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


def test_a_frozen_board_times_out_and_a_reset_recovers(tmp_path: Path, backend: str) -> None:
    with board(backend, tmp_path, "--channels", "1") as b, serial_server(tmp_path, b) as server:
        proc = b.proc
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


def test_a_link_that_corrupts_frames_still_runs(tmp_path: Path, backend: str) -> None:
    corrupting = board(backend, tmp_path, "--channels", "1", "--corrupt-every", "5")
    with corrupting as b, serial_server(tmp_path, b) as server:
        traj = server.upload({"kind": "steps", "steps": [{"T_C": 28, "hold_s": 3}]})
        run = server.start_run(traj["id"])
        done = server.wait_run(run["id"], timeout_s=30)
        assert done["state"] == "complete", done["reason"]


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


def test_a_hot_plant_trips_the_boards_own_over_temperature_limit(tmp_path: Path, backend: str) -> None:
    """The board's trip set below the loop's limit: the board, not the loop, stops the heating."""
    with board(backend, tmp_path, "--channels", "1") as b:
        rig = rig_file(tmp_path, b.device, backend, board_trip_C=27.0)  # the loop's limit stays 90 °C
        with started(Server(tmp_path, speed=None, args=("--rig", str(rig)))) as server:
            traj = server.upload({"kind": "steps", "steps": [{"T_C": 35, "hold_s": 30}]})
            run = server.start_run(traj["id"], controller="model")
            done = server.wait_run(run["id"], timeout_s=60)
            assert done["state"] == "tripped", done
            assert "the board's own over-temperature trip" in done["reason"], done["reason"]
            table = rows(server, run["id"])
            T = [float(r["T_meas_C"]) for r in table]
            assert 26.0 < max(T) < 30.0, max(T)  # stopped near the board's 27 °C, not the loop's 90 °C
            h = server.wait_for(lambda h: not any(h["latest"]["switch"]), timeout_s=10)
            assert h["safety"]["tripped"]
    if backend == "qemu":
        latched = [e for e in b.outputs_events() if e.state & p.BoardState.OVERTEMP_TRIPPED]
        assert latched and latched[0].mask == 0, b.outputs_events()[-5:]


def test_host_silence_trips_the_boards_watchdog_within_50_ms(tmp_path: Path, backend: str) -> None:
    with board(backend, tmp_path, "--channels", "1") as b:
        link = HostLink(b.device)
        try:
            link.arm(watchdog_ms=50)
            assert link.drive(True, 10.0, until=lambda s: s.outputs_mask == 1), "the output never came on"
            link.drive(True, 0.3)  # on, and fed, for a while
            tripped = link.listen(5.0, until=lambda s: bool(s.state & p.BoardState.WATCHDOG_TRIPPED))
            assert tripped is not None, "the board's watchdog did not trip"
            assert tripped.outputs_mask == 0
        finally:
            link.close()
    if backend == "qemu":
        # On the firmware's own clock: off exactly watchdog_ms after the last bytes
        # came (its clock steps 2 ms at a time: one step more if that pass came late).
        events = b.outputs_events()
        trips = [
            e
            for prev, e in zip(events, events[1:], strict=False)
            if prev.mask == 1 and e.state & p.BoardState.WATCHDOG_TRIPPED  # on until then
        ]
        assert len(trips) == 1, events[-8:]
        trip = trips[0]
        assert trip.mask == 0
        assert 50 <= trip.ms - trip.rx_ms <= 52, trip


def test_corrupted_frames_to_the_board_are_dropped_and_counted(tmp_path: Path, backend: str) -> None:
    with board(backend, tmp_path, "--channels", "1") as b:
        link = HostLink(b.device)
        try:
            link.arm()
            assert link.drive(False, 10.0, until=lambda s: s.outputs_mask == 0 and s.rx_errors == 0)
            errors_before = link.samples[-1].rx_errors
            # OUTPUTS "on" with a bad CRC, ten times, between good "off" frames.
            for _ in range(10):
                link.send(p.MsgType.OUTPUTS, p.outputs_payload([True]), corrupt=True)
                link.send(p.MsgType.OUTPUTS, p.outputs_payload([False]))
                time.sleep(0.002)
            counted = link.drive(False, 10.0, until=lambda s: s.rx_errors >= errors_before + 10)
            assert counted, [s.rx_errors for s in link.samples[-5:]]
            assert all(s.outputs_mask == 0 for s in link.samples), "a corrupted frame was obeyed"
            assert not link.samples[-1].state & p.BoardState.WATCHDOG_TRIPPED  # the good frames fed it
        finally:
            link.close()
    if backend == "qemu":
        assert all(e.mask == 0 for e in b.outputs_events())
