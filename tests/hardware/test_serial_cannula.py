"""A joint run on the serial board's cannula, end to end with no board: the emulator simulating
rigs/serial-cannula.toml (`python -m smalab.hardware.emulator --rig ...`: the wires, each joint
balanced as the sim driver does, each joint's encoder on its channel's field) on a
pseudo-terminal, `smalab serve --rig` that rig file on it, real HTTP. The run completes; its
recorded angles come from the board's encoder fields and follow both the reference and the
emulator's joints (the same rig replayed through the sim driver with the run's recorded
switches); the loop never heats both wires of a pair (docs/joints.md, "Joint runs")."""

from __future__ import annotations

import csv
import io
import re
from pathlib import Path

import numpy as np
import pytest

from smalab.backend.rigfile import load_rig_file
from smalab.hardware.sim_driver import SimDriver
from tests.hardware.boards import board
from tests.hardware.test_serial_rig import started
from tests.server import Server

ROOT = Path(__file__).resolve().parents[2]
CANNULA = ROOT / "rigs" / "serial-cannula.toml"
pytestmark = pytest.mark.timeout(480)
COMMS_SLACK_MS = 500  # a board, a server and a 23 s run on a loaded machine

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


def test_a_joint_run_on_the_emulated_cannula_records_the_boards_joint_angles(tmp_path: Path) -> None:
    with board("emulator", tmp_path, "--rig", str(CANNULA)) as b:
        rig = tmp_path / "serial-cannula.toml"
        text = re.sub(r'(?m)^device = ".*"', f'device = "{b.device}"', CANNULA.read_text())
        # The emulator is an ordinary process on a shared machine: at load 10 on 2 cores its
        # SAMPLEs have come over 100 ms apart (docs/hardware.md); a board's are not. Slack, as
        # test_serial_rig.py gives QEMU.
        text = text.replace("comms_timeout_ms = 100 ", f"comms_timeout_ms = {COMMS_SLACK_MS} ")
        assert f"comms_timeout_ms = {COMMS_SLACK_MS} " in text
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
    replay = replayed_angles_deg(sw)
    assert float(np.abs(replay[-1, 0])) > 4.0  # the replay bends too: the check can fail
    assert float(np.abs(angle - replay).max()) < 1.0, float(np.abs(angle - replay).max())
