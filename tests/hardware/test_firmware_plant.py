"""The firmware's rig-in-the-loop plant (hardware/firmware/plant/, C++) against
the simulated rig (smalab.sim): the same open-loop pulse train, noise off,
gives the same wire temperature (to 1e-6 °C: both integrate Eq. 11 with Eq.
12's a1 exactly per 2 ms tick), the same reading to within the MAX31865's
code step (the plant converts through the board's 15-bit code, 0.034 °C a
step, the sim rounds to 0.01 °C: at most 0.02 °C apart), and the same
encoder counts."""

from __future__ import annotations

import os
import subprocess
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from smalab.sim.params import RigParams, RTDParams
from smalab.sim.rig import SimRig, encoder_counts

FIRMWARE = Path(__file__).resolve().parents[2] / "hardware" / "firmware"
BUILD = Path(os.environ.get("FIRMWARE_BUILD_DIR", FIRMWARE / "build"))
TRUE_TOLERANCE_C = 1e-6
READING_TOLERANCE_C = 0.02 + 1e-9


@pytest.fixture(scope="module")
def plant_pulse() -> Path:
    """The host build of the plant's pulse driver (run-tests builds it too)."""
    subprocess.run(
        ["cmake", "-S", str(FIRMWARE), "-B", str(BUILD), "-DCMAKE_BUILD_TYPE=Debug"],
        check=True,
        capture_output=True,
        timeout=300,
    )
    subprocess.run(
        ["cmake", "--build", str(BUILD), "--target", "plant_pulse"],
        check=True,
        capture_output=True,
        timeout=300,
    )
    return BUILD / "plant_pulse"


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
