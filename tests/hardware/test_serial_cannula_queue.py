"""A queued joint run is planned for the state it starts in (docs/joints.md, "A queued joint
run"), through a real `smalab serve` on the emulated serial cannula (rigs/serial-cannula.toml:
a rig that, like a real one and unlike the sim driver, keeps its state from one run to the
next). Queued behind a run that leaves wire 0 hot and the joint bent, the joint run is
re-planned at its start from the readings then: its recorded plan starts there (wire 0 first
cools below M_f, then wire 1 bends the joint), and the switch rule holds in its recorded data.
Queued unstretched behind the same, a trajectory whose plan no longer fits is not started and
says why."""

from __future__ import annotations

import csv
import io
import json
import re
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from smalab.backend.storage import runfile
from tests.hardware.boards import board
from tests.hardware.test_serial_rig import started
from tests.server import Server

ROOT = Path(__file__).resolve().parents[2]
CANNULA = ROOT / "rigs" / "serial-cannula.toml"
pytestmark = pytest.mark.timeout(600)
M_F_C = 28.0  # the rig's wires' M_f (its [wire] defaults)
# Slack for an emulator on a loaded 2-core machine, as test_serial_cannula.py gives. (Not for the
# loop's stall trip: the host's ticks falling behind the board's clock in a stall inflate the rate
# check's °C/s, and a stall the trip allowed would end the run on the rate instead.)
SLACK = {"comms_timeout_ms": 1000}
# Wire 0 alone, up a gentle ramp to 45 °C (1.53 °C/s, under the quasi-static 1.6): bends joint 0 up
HOT = {"kind": "table", "t_s": [0, 15, 16], "values": [22, 45, 45], "sample_s": 0.2}
DOWN = {"kind": "steps", "variable": "angle_deg", "joint": 0, "steps": [{"angle_deg": -3, "hold_s": 10}]}


def _col(rows: list[dict[str, str]], name: str) -> np.ndarray:
    return np.array([float(r[name]) if r[name] not in ("", "nan") else np.nan for r in rows])


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    tmp = tmp_path_factory.mktemp("cannulaq")
    with board("emulator", tmp, "--rig", str(CANNULA)) as b:
        text = re.sub(r'(?m)^device = ".*"', f'device = "{b.device}"', CANNULA.read_text())
        for key, value in SLACK.items():
            text, n = re.subn(rf"(?m)^{key} = \d+", f"{key} = {value}", text)
            assert n == 1, key
        rig = tmp / "serial-cannula.toml"
        rig.write_text(text)
        with started(Server(tmp, speed=None, args=("--rig", str(rig)))) as srv:
            yield srv


def _heat_wire_0(server: Server) -> int:
    hot = server.upload(HOT)
    r = server.http.post(
        "/api/runs",
        json={"wires": [{"wire": 0, "trajectory_id": hot["id"], "controller": "model"}]},
    )
    assert r.status_code == 201, r.text
    return int(r.json()["id"])


def test_a_joint_run_that_no_longer_fits_its_start_is_refused_in_words(server: Server) -> None:
    """From 0° a move up fits; from the hot, bent joint the same trajectory is a move down at once
    (wire 1, once wire 0 has cooled) and back up 0.4 s later: sooner than wire 1 can cool. (First:
    the rig at rest at 0°, as the server starts; the test after it starts from what this leaves.)"""
    a = _heat_wire_0(server)
    back = {"kind": "steps", "variable": "angle_deg", "joint": 0,
            "steps": [{"angle_deg": 0, "hold_s": 0.4}, {"angle_deg": 10, "hold_s": 5}]}  # fmt: skip
    r = server.http.post("/api/runs", json={"joints": {"trajectory": back}, "controller": "model"})
    assert r.status_code == 201, r.text
    ended = server.wait_run(a, 180)
    assert ended["state"] == "complete", ended["reason"]
    done = server.wait_run(r.json()["id"], 120)
    assert done["state"] == "stopped", done
    assert done["reason"].startswith("it cannot run: from the state it starts in (wire 0 at"), done["reason"]
    assert "the plan no longer fits" in done["reason"] and "cooling" in done["reason"], done["reason"]
    assert done["started_s"] is None
    assert not (server.storage / "runs" / f"run-{done['id']:06d}.h5").exists()  # nothing started


def test_a_queued_joint_run_is_planned_from_the_hot_bent_joint_it_starts_with(server: Server) -> None:
    a = _heat_wire_0(server)
    r = server.http.post("/api/runs", json={"joints": {"trajectory": DOWN}, "controller": "model"})
    assert r.status_code == 201, r.text
    b = r.json()
    assert b["state"] == "queued", b
    created = b["joint_run"]["plan"]["joints"][0]
    assert created["start"] is None  # planned at creation for a cold joint at 0°
    ended = server.wait_run(a, 180)
    assert ended["state"] == "complete", ended["reason"]
    done = server.wait_run(b["id"], 300)
    assert done["state"] == "complete", done["reason"]

    rows = list(csv.DictReader(io.StringIO(server.http.get(f"/api/runs/{b['id']}/data.csv").text)))
    T0, T1 = _col(rows, "T_meas_C"), _col(rows, "T_meas_C_1")
    angle = _col(rows, "angle_deg_j0")
    assert T0[0] > 40.0 and angle[0] > 1.0, (T0[0], angle[0])  # it did start hot and bent

    joint = done["joint_run"]
    start = joint["start"]
    assert start["replanned"] is True and start["why"].startswith("wire 0 at"), start
    plan = joint["plan"]["joints"][0]
    # the recorded plan starts from the readings at its start (the last before its first tick)
    assert plan["start"]["T_C"] == start["joints"][0]["T_C"]
    assert abs(plan["start"]["T_C"][0] - T0[0]) < 1.0 and abs(plan["start"]["T_C"][1] - T1[0]) < 1.0
    assert abs(plan["start"]["angle_deg"] - angle[0]) < 0.5
    wait = plan["waits"][0]
    assert wait["start_s"] == 0.0 and wait["reason"].startswith(f"wire 0 cooling below {M_F_C:.1f} °C")
    assert "left hot by the run before" in wait["reason"] and wait["end_s"] > 15.0
    assert plan["execution_s"] > created["execution_s"] + 15.0  # the cooling it needs, planned
    heat_b = [i for i, v in enumerate(plan["T_ref_C"][1]) if v is not None]
    assert plan["t_s"][heat_b[0]] >= wait["end_s"] - 1e-6  # wire 1's program only after the cooling
    assert [w["kind"] for w in done["wires"]][:2] == ["joint_plan"] * 2

    # The switch rule in the recorded data: wire 1 heated only once wire 0 reads below M_f.
    sw0, sw1 = _col(rows, "switch").astype(bool), _col(rows, "switch_1").astype(bool)
    first_b = int(np.flatnonzero(sw1)[0])
    assert T0[first_b] < M_F_C  # the loop's guard: below M_f when wire 1's switch first closed
    assert float(T0[sw1].max()) < M_F_C + 0.1  # and after (0.1 °C: the RTD's noise on a cooling wire)
    assert first_b * 0.002 > 15.0  # the wait was real (s of run time)
    assert not sw0.any()  # wire 0 (up) never heated: the joint went down
    # Bent down by wire 1 from where it started. Not to the trajectory's -3° within a degree: a pair
    # left bent holds stresses a reading does not show, and the plan takes it as at rest there
    # (docs/joints.md: it went past, to about -12°, on this emulator)
    assert angle[-1] < angle[0] - 5.0, (angle[0], angle[-1])
    attrs = runfile.read_attrs(server.storage / "runs" / f"run-{b['id']:06d}.h5")
    assert json.loads(attrs["joint_run"])["start"] == start  # its file carries it too
