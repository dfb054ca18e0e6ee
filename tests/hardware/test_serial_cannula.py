"""A joint run on the serial board's cannula, end to end with no board, on both board backends
(tests/hardware/boards.py): the emulator simulating rigs/serial-cannula.toml (`python -m
smalab.hardware.emulator --rig ...`: the wires, each joint balanced as the sim driver does, each
joint's encoder on its channel's field), and the firmware itself on QEMU with the rig in the
loop (`run-qemu` with the rig file's channels and `--joint`s: the C++ plant's joints,
plant/joint_plant.hpp, on the firmware's encoder fields). Each on a pseudo-terminal, `smalab
serve --rig` that rig file on it, real HTTP. The run completes; its recorded angles come from
the board's encoder fields and follow both the reference and the simulated joints (the same rig
replayed through the sim driver with the run's recorded switches); the loop never heats both
wires of a pair (docs/joints.md, "Joint runs")."""

from __future__ import annotations

import csv
import io
import re
from pathlib import Path

import numpy as np
import pytest

from smalab.backend.rigfile import load_rig_file
from smalab.hardware.sim_driver import SimDriver
from tests.hardware.boards import Board, board
from tests.hardware.test_serial_rig import QEMU_SLACK, started
from tests.server import Server

ROOT = Path(__file__).resolve().parents[2]
CANNULA = ROOT / "rigs" / "serial-cannula.toml"
pytestmark = pytest.mark.timeout(480)
COMMS_SLACK_MS = 500  # a board, a server and a 23 s run on a loaded machine
EDGE_MATCH_MS = 60.0  # the two clocks drift apart by less than this between two edges (200 ms)
CLOCK_DRIFT = 0.2  # and by less than this share of a longer gap (QEMU starved a fifth of the time)
READING_AGE_TICKS = 40  # 80 ms: a conversion (20 ms), the link and the host's tick, with slack
# The trace dates each mask change at its pass, not at each plant tick: a pass that catches up
# ticks QEMU could not deliver steps them all with its mask, so the replayed heating can be off
# by a tick or two, a count or two of angle where the wire transforms steeply. Measured on QEMU:
# 2 counts (0.176 deg) at most, 1 at the end; the tolerance is 0.3 deg (3.4 counts).
REPLAY_TOLERANCE_DEG = 0.3

# Joint 0 bends to 6° by 8 s and holds; joint 1 holds 0°. The plan preheats wire 0 first
# (about 9 s), so the run lasts about 23 s of real time.
TRAJECTORY = {
    "joints": [
        {"kind": "table", "variable": "angle_deg", "joint": 0, "t_s": [0, 8, 14], "values": [0, 6, 6],
         "sample_s": 1},
        {"kind": "table", "variable": "angle_deg", "joint": 1, "t_s": [0, 14], "values": [0, 0],
         "sample_s": 1},
    ]
}  # fmt: skip


def _col(rows: list[dict[str, str]], name: str) -> np.ndarray:
    return np.array([float(r[name]) if r[name] not in ("", "nan") else np.nan for r in rows])


def replayed_angles_deg(switch: np.ndarray) -> np.ndarray:
    """The emulator's joints for these switch states per tick: the rig file's rig through the
    sim driver (what the emulator runs), read each tick, in degrees (n, joints)."""
    spec = load_rig_file(CANNULA)
    sim = SimDriver(spec.rig, seed=spec.seed)
    sim.open()
    cpd = np.array([j.counts_per_deg for j in spec.rig.joints])
    out = np.empty((len(switch), len(cpd)))
    for k, sw in enumerate(switch):
        sim.write([bool(v) for v in sw])
        counts = sim.read().joint_counts
        assert counts is not None
        out[k] = np.asarray(counts) / cpd
    return out


def firmware_switches(b: Board) -> np.ndarray:
    """What the firmware's plant was stepped with, per 2 ms tick of emulated time from power-on,
    from the trace's `out` lines (the mask whenever it changed, at its emulated ms): the tick
    ending at ms m used the mask of the last change at or before m (qemu/main.cpp steps the
    plant after the pass's outputs). Shape (ticks, 4)."""
    events = b.outputs_events()
    ms = np.array([e.ms for e in events])
    masks = np.array([e.mask for e in events])
    end_ms = 2 * (np.arange(b.last_stats()["ms"] // 2) + 1)
    mask = masks[np.searchsorted(ms, end_ms, side="right") - 1]
    return np.column_stack([(mask >> c) & 1 for c in range(4)]).astype(bool)


def host_to_emulated_ms(t_host_ms: np.ndarray, sw0_host: np.ndarray, sw0_fw: np.ndarray) -> np.ndarray:
    """The run's host times on the firmware's clock: wire 0's rising edges are the same OUTPUTS
    seen by both (the host's CSV and the firmware's ticks); between them, linear. The edges are
    paired in order, each host edge with the firmware's nearest to where the last pair puts it
    (a pulse whose on and off reached a starved QEMU in one pass never showed there)."""
    before = np.concatenate([[False], sw0_host[:-1]])  # off before the run's first row
    host = t_host_ms[~before & sw0_host]
    fw = 2.0 * (np.flatnonzero(~sw0_fw[:-1] & sw0_fw[1:]) + 2)  # the end of the tick that turned on
    assert len(host) > 20 and len(fw) > 20, (len(host), len(fw))
    offset, last = fw[0] - host[0], host[0]  # the first: the plan's long preheat
    pairs = []
    for h in host:
        k = int(np.argmin(np.abs(fw - (h + offset))))
        # The firmware's clock loses at most CLOCK_DRIFT of the host's in a gap with no edges.
        if abs(fw[k] - (h + offset)) < EDGE_MATCH_MS + CLOCK_DRIFT * (h - last):
            pairs.append((h, fw[k]))
            offset, last = fw[k] - h, h
    assert len(pairs) > 0.9 * len(host), (len(pairs), len(host), len(fw))  # nearly every edge reached it
    hp, fp = np.array(pairs).T
    mapped: np.ndarray = np.interp(t_host_ms, hp, fp)
    mapped[t_host_ms < hp[0]] = t_host_ms[t_host_ms < hp[0]] + fp[0] - hp[0]
    mapped[t_host_ms > hp[-1]] = t_host_ms[t_host_ms > hp[-1]] + fp[-1] - hp[-1]
    return mapped


def assert_no_byte_lost_once_the_host_came(b: Board) -> None:
    """QEMU: from a second after the host's first bytes, the firmware dropped no frame and lost no
    byte. Before the host opens the PTY nobody reads it (run-qemu's holder only keeps it open),
    so the board's SAMPLEs (33 bytes at 4 channels, 50 a second) fill it and the firmware drops
    whole frames, as a board does with a full USB buffer: tens of them, while the server starts."""
    if b.backend != "qemu":
        return
    came = next(e.ms for e in b.outputs_events() if e.rx_ms > 0)
    stats = b.stats()
    first = next(s for s in stats if s["ms"] >= came + 1000)
    last = stats[-1]
    assert last["ms"] > first["ms"] + 15_000, (first, last)  # the run lies between them
    assert last["rx_overflows"] == 0 and last["tx_dropped"] == first["tx_dropped"], (first, last)


def test_a_joint_run_on_the_cannula_records_the_boards_joint_angles(tmp_path: Path, backend: str) -> None:
    with board(backend, tmp_path, "--rig", str(CANNULA)) as b:
        rig = tmp_path / "serial-cannula.toml"
        text = re.sub(r'(?m)^device = ".*"', f'device = "{b.device}"', CANNULA.read_text())
        # The emulator is an ordinary process on a shared machine: at load 10 on 2 cores its
        # SAMPLEs have come over 100 ms apart (docs/hardware.md); a board's are not. Slack, as
        # test_serial_rig.py gives QEMU.
        text = text.replace("comms_timeout_ms = 100 ", f"comms_timeout_ms = {COMMS_SLACK_MS} ")
        assert f"comms_timeout_ms = {COMMS_SLACK_MS} " in text
        if backend == "qemu":  # QEMU on a busy machine: the board's watchdog slack (test_serial_rig.py)
            text = text.replace("watchdog_ms = 50 ", f"watchdog_ms = {QEMU_SLACK['watchdog_ms']} ")
            assert f"watchdog_ms = {QEMU_SLACK['watchdog_ms']} " in text
        rig.write_text(text)
        with started(Server(tmp_path, speed=None, args=("--rig", str(rig)))) as server:
            h = server.http.get("/api/health").json()
            assert h["driver"] == "serial" and h["n_wires"] == 4 and not h["safety"]["tripped"], h
            joints = server.http.get("/api/rig").json()["joints"]
            assert [(j["name"], j["wires"]) for j in joints] == [("proximal", [0, 1]), ("distal", [2, 3])]
            up = server.upload(TRAJECTORY)
            r = server.http.post(
                "/api/runs", json={"joints": {"trajectory_id": up["id"]}, "controller": "model", "seed": 1}
            )
            assert r.status_code == 201, r.text
            done = server.wait_run(r.json()["id"], timeout_s=180)
            assert done["state"] == "complete", done["reason"]
            csv_text = server.http.get(f"/api/runs/{done['id']}/data.csv").text
        assert_no_byte_lost_once_the_host_came(b)
        if backend == "qemu":  # the firmware took both joints (a refused one would count as ignored)
            boot = next(ln for ln in b.trace_text().splitlines() if ln.startswith("boot "))
            assert " joints=2 " in boot and " ignored_options=0 " in boot, boot
        trace_board = b  # its trace file outlives the board
    rows = list(csv.DictReader(io.StringIO(csv_text)))
    assert len(rows) >= 0.95 * 20 * 500  # over 20 s at 500 Hz, every tick kept
    angle = np.column_stack([_col(rows, "angle_deg_j0"), _col(rows, "angle_deg_j1")])
    ref0 = _col(rows, "angle_ref_deg_j0")
    counts0 = _col(rows, "joint_counts_j0")
    # The angles are the board's encoder fields over counts_per_deg (11.377778 per degree).
    assert np.allclose(angle[:, 0], counts0 / 11.377778, atol=1e-3)
    # They follow the reference: joint 0 ends near 6°, joint 1 never moves.
    assert 5.0 < angle[-1, 0] < 7.0, angle[-1]
    assert float(np.nanmax(np.abs(angle[:, 1]))) < 0.2
    late = np.isfinite(ref0) & (_col(rows, "t_traj_s") > 16.0)
    assert late.sum() > 1000 and float(np.abs(angle[late, 0] - ref0[late]).mean()) < 1.0
    # And the emulator's joints: the same rig, driven with the switches the run recorded.
    sw = np.column_stack([_col(rows, f"switch{s}") for s in ("", "_1", "_2", "_3")]).astype(bool)
    assert not (sw[:, 0] & sw[:, 1]).any() and not (sw[:, 2] & sw[:, 3]).any()  # never both of a pair
    if backend == "emulator":
        replay = replayed_angles_deg(sw)  # the emulator steps its rig once per host tick
        assert float(np.abs(replay[-1, 0])) > 4.0  # the replay bends too: the check can fail
        assert float(np.abs(angle - replay).max()) < 1.0, float(np.abs(angle - replay).max())
        return
    # The firmware's plant steps on its own clock, which runs slow when QEMU is starved: replay
    # what its trace says it was stepped with, and read it at the host rows' times on that clock.
    fw_sw = firmware_switches(trace_board)
    at = np.rint(host_to_emulated_ms(_col(rows, "t_s") * 1000.0, sw[:, 0], fw_sw[:, 0]) / 2.0).astype(int) - 1
    per_tick = replayed_angles_deg(fw_sw)
    assert float(np.abs(per_tick[at[-1], 0])) > 4.0  # the replay bends too: the check can fail
    # A row's angle is a reading some ms old (its conversion, the link, the balance's one-a-tick
    # solve): it must equal the replay at some tick of the READING_AGE_TICKS before its time
    # (and a few after, for the edge-to-edge clock mapping), to within REPLAY_TOLERANCE_DEG.
    window = [per_tick[np.clip(at + k, 0, len(per_tick) - 1)] for k in range(-READING_AGE_TICKS, 6)]
    err = np.min([np.abs(angle - w) for w in window], axis=0)
    assert float(err.max()) < REPLAY_TOLERANCE_DEG, (err.max(axis=0), int(np.argmax(err[:, 0])))
