"""The firmware's rig-in-the-loop plant (hardware/firmware/plant/, C++) against
the simulated rig (smalab.sim): the same open-loop pulse train, noise off,
gives the same wire temperature (to 1e-6 °C: both integrate Eq. 11 with Eq.
12's a1 exactly per 2 ms tick), the same reading to within the MAX31865's
code step (the plant converts through the board's 15-bit code, 0.034 °C a
step, the sim rounds to 0.01 °C: at most 0.02 °C apart), and the same
encoder counts. With a joint (plant_joints): the same switch sequence through the
C++ joint plant and through the sim driver's joint (sim/joint_plant.py's
balance of sim/joint_model.py's hysteretic pair) gives the same temperatures and
angles (JOINT_ANGLE_TOLERANCE_DEG) and the same encoder counts."""

from __future__ import annotations

import os
import subprocess
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from smalab.hardware.sim_driver import SimDriver
from smalab.sim.params import RigParams, RTDParams, SimJoint
from smalab.sim.rig import SimRig, encoder_counts

FIRMWARE = Path(__file__).resolve().parents[2] / "hardware" / "firmware"
BUILD = Path(os.environ.get("FIRMWARE_BUILD_DIR", FIRMWARE / "build"))
TRUE_TOLERANCE_C = 1e-6
READING_TOLERANCE_C = 0.02 + 1e-9
# Both sides in double, the same Brent iterations (the C++ is scipy's brentq line for
# line): the solver's xtol of 1e-9 MPa is 1.6e-12 rad of angle (dphi/dsigma = 1/(E_M g),
# g = d/(2 l)); what is left is libm's last bits carried through the wires' histories.
# Measured: 3e-12 deg at most over JOINT_SEQUENCE; the tolerance is 1e-9 deg.
JOINT_ANGLE_TOLERANCE_DEG = 1e-9
COUNTS_PER_DEG = 11.377778


def _build(target: str) -> Path:
    subprocess.run(
        ["cmake", "-S", str(FIRMWARE), "-B", str(BUILD), "-DCMAKE_BUILD_TYPE=Debug"],
        check=True,
        capture_output=True,
        timeout=300,
    )
    subprocess.run(
        ["cmake", "--build", str(BUILD), "--target", target],
        check=True,
        capture_output=True,
        timeout=300,
    )
    return BUILD / target


@pytest.fixture(scope="module")
def plant_pulse() -> Path:
    """The host build of the plant's pulse driver (run-tests builds it too)."""
    return _build("plant_pulse")


@pytest.fixture(scope="module")
def plant_joints() -> Path:
    """The host build of the plant with joints, open loop from a schedule."""
    return _build("plant_joints")


def firmware_plant(exe: Path, width_ms: int, period_ms: int, duration_s: float) -> np.ndarray:
    out = subprocess.run(
        [str(exe), str(width_ms), str(period_ms), str(duration_s), "0"],
        check=True,
        capture_output=True,
        text=True,
        timeout=60,
    ).stdout
    return np.loadtxt(out.splitlines(), ndmin=2)  # tick, T_true_C, lagged_C, T_meas_C, encoder_counts


@pytest.mark.parametrize(("width_ms", "period_ms", "duration_s"), [(20, 200, 10.0), (100, 200, 60.0)])
def test_the_same_pulse_gives_the_same_temperatures_as_sim(
    plant_pulse: Path, width_ms: int, period_ms: int, duration_s: float
) -> None:
    rig = replace(RigParams(), rtd=RTDParams(noise_C=0.0))
    n = round(duration_s / rig.tick_s)
    t_ms = np.arange(n) * round(rig.tick_s * 1000)
    switch = ((t_ms % period_ms) < width_ms)[:, None]
    sim = SimRig(rig, seed=0).step(switch)

    fw = firmware_plant(plant_pulse, width_ms, period_ms, duration_s)
    ticks = fw[:, 0].astype(np.int64) - 1  # the tick each conversion ended
    assert len(ticks) == n // 10  # 50 Hz conversions at 2 ms ticks
    assert np.abs(fw[:, 1] - sim.T_true_C[ticks, 0]).max() < TRUE_TOLERANCE_C
    assert np.abs(fw[:, 3] - sim.T_meas_C[ticks, 0]).max() <= READING_TOLERANCE_C
    enc = encoder_counts(sim.T_true_C[ticks], rig)[:, 0]
    np.testing.assert_array_equal(fw[:, 4].astype(np.int64), enc)
    assert sim.T_true_C.max() - rig.ambient_C > 4.0  # the pulse did heat the wire


def _pwm(mask: int, on_ms: int, period_ms: int, seconds: float) -> list[tuple[int, int]]:
    """(ticks, mask) segments: mask on for on_ms of every period_ms (2 ms ticks)."""
    return [(on_ms // 2, mask), ((period_ms - on_ms) // 2, 0)] * round(seconds * 1000 / period_ms)


# Heat wire a (70 % of each 200 ms), cool 40 s (below M_f), the antagonist b likewise, cool,
# then a partial cycle on a: heat part-way, cool a little, heat again.
JOINT_SEQUENCE = (
    _pwm(1, 140, 200, 20.0) + [(20_000, 0)] + _pwm(2, 140, 200, 20.0) + [(15_000, 0)]
    + _pwm(1, 100, 200, 6.0) + [(2_500, 0)] + _pwm(1, 100, 200, 6.0) + [(5_000, 0)]
)  # fmt: skip


def test_the_joint_plant_agrees_with_the_sim_drivers_joint(plant_joints: Path) -> None:
    schedule = "".join(f"{n} {m:x}\n" for n, m in JOINT_SEQUENCE)
    out = subprocess.run(
        [str(plant_joints), "2", f"0,1,0,{COUNTS_PER_DEG},0.5"],
        input=schedule,
        check=True,
        capture_output=True,
        text=True,
        timeout=60,
    ).stdout
    fw = np.loadtxt(out.splitlines(), ndmin=2)  # tick, T_a, T_b, angle_rad, counts per conversion

    joint = SimJoint(wires=(0, 1), mount=0.5, counts_per_deg=COUNTS_PER_DEG)
    rig = RigParams(n_wires=2, rtd=RTDParams(noise_C=0.0), joints=(joint,))
    sim = SimDriver(rig, seed=0)
    sim.open()
    rows = []
    tick = 0
    for n, mask in JOINT_SEQUENCE:
        for _ in range(n):
            sim.write([bool(mask & 1), bool(mask & 2)])
            tick += 1
            if tick % 10 == 0:  # a conversion: the driver has flushed
                r = sim.read()
                assert r.T_true_C is not None and r.joint_counts is not None
                rows.append((tick, *r.T_true_C, sim.joints[0].angle_rad, r.joint_counts[0]))
    py = np.array(rows)
    np.testing.assert_array_equal(fw[:, 0], py[:, 0])
    assert np.abs(fw[:, 1:3] - py[:, 1:3]).max() < TRUE_TOLERANCE_C
    # The C++ solves a block's balances one per tick and publishes them a few ticks after the
    # block's end (a conversion later); the sim driver at once. Compare where both are settled.
    settled = fw[:, 0] % 100 != 0
    assert np.degrees(np.abs(fw[settled, 3] - py[settled, 3])).max() < JOINT_ANGLE_TOLERANCE_DEG
    np.testing.assert_array_equal(fw[settled, 4], py[settled, 4])
    # The sequence did what it says: a bent up, b bent down past zero, the partial cycle moved.
    deg = np.degrees(py[:, 3])
    assert deg.max() > 8.0 and deg.min() < -8.0, (deg.max(), deg.min())
    assert py[:, 1].max() > 50.0 and py[:, 2].max() > 50.0  # both wires well past A_s (39.5 °C)


@pytest.mark.parametrize(
    ("joints", "words"),
    [
        (["0,0,0"], "its two wires must be on different channels"),
        (["0,1,4"], "channel 4 is not on a board of --channels 4"),
        (["0,1,0", "1,2,1"], "a wire channel is in two joints"),
        (["0,1,0", "2,3,0"], "two joints on encoder channel 0"),
        (["0,1,0,0"], "COUNTS_PER_DEG must be > 0"),
        (["0,1,0,11.4,1.0"], "MOUNT must be in (0, 1)"),
        (["0;1;0"], "expected A,B,ENC[,COUNTS_PER_DEG[,MOUNT]]"),
    ],
)
def test_run_qemu_refuses_a_bad_joint_in_words_before_it_starts(joints: list[str], words: str) -> None:
    args = [a for j in joints for a in ("--joint", j)]
    r = subprocess.run(
        ["bash", str(FIRMWARE / "run-qemu"), "--channels", "4", *args],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert r.returncode == 2 and words in r.stderr, (r.returncode, r.stderr)
    assert r.stdout == ""  # no device announced: nothing started
