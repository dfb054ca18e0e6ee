"""Issue 11 §1's checks on the single-wire simulated rig (sim.rig.SimRig, the encoder's strain):
the rig's wire is the one-way wire with hysteresis (sim/hysteresis.py), not its heating curve."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from smalab.sim import geometry, hysteresis
from smalab.sim.params import LoadParams, RigParams
from smalab.sim.rig import Block, SimRig, encoder_counts

PERIOD = 100  # ticks: 200 ms


def _heat_then_cool(rig: RigParams, heat_s: float = 120.0, cool_s: float = 150.0) -> Block:
    """90 % duty at 2 A (about 83 °C at steady state), then off: one Block of the whole run."""
    n_heat, n_cool = round(heat_s / rig.tick_s), round(cool_s / rig.tick_s)
    sw = np.zeros((n_heat + n_cool, 1), dtype=np.bool_)
    sw[:n_heat, 0] = (np.arange(n_heat) % PERIOD) < 0.9 * PERIOD
    return SimRig(rig, seed=0).step(sw)


def _encoder_strain(block: Block, rig: RigParams) -> np.ndarray:
    return np.asarray(geometry.measured_strain(block.encoder_counts[:, 0], rig.encoder, rig.true_wire))


def test_no_load_the_arc_is_recovered_and_stays_on_cooling() -> None:
    rig = RigParams()
    block = _heat_then_cool(rig)
    eps = _encoder_strain(block, rig)
    hot = int(np.argmax(block.T_true_C[:, 0]))
    assert block.T_true_C[hot, 0] > 80.0 and block.T_true_C[-1, 0] < rig.true_wire.M_f_C
    assert eps[0] == pytest.approx(rig.true_wire.eps_L, abs=4e-5)  # straight at the start
    assert eps[hot] < 1e-4  # the arc recovered (the encoder's resolution is 3.2e-5)
    assert np.max(eps[hot:]) < 1e-4  # and kept as the wire cools back into martensite
    # the heating curve would have straightened it again (what the rig did before)
    cold_curve = geometry.measured_strain(
        encoder_counts(block.T_true_C[-1:], rig)[:, 0], rig.encoder, rig.true_wire
    )
    assert cold_curve[0] > 0.019


def test_under_a_constant_200_MPa_load_it_straightens_on_cooling() -> None:
    rig = replace(RigParams(), load=LoadParams(sigma_MPa=200.0))
    block = _heat_then_cool(rig)
    eps = _encoder_strain(block, rig)
    wire = rig.true_wire
    hot = int(np.argmax(block.T_true_C[:, 0]))
    assert eps[hot] < 200.0 / wire.E_A_MPa + 1e-4  # the arc, plus the elastic sigma / E_A
    # cooled below M_f under 200 MPa (above sigma_f^cr): detwinned, straight again
    assert eps[-1] == pytest.approx(wire.eps_L + 200.0 / wire.E_M_MPa, abs=4e-5)


def test_the_strain_temperature_loop_under_load_has_the_chosen_width() -> None:
    sigma = 200.0
    rig = replace(RigParams(), load=LoadParams(sigma_MPa=sigma))
    block = _heat_then_cool(rig)
    eps, T = _encoder_strain(block, rig), block.T_true_C[:, 0]
    mid = 0.5 * rig.true_wire.eps_L + sigma / hysteresis.modulus(0.5, rig.true_wire)
    hot = int(np.argmax(T))
    heat = T[int(np.argmax(eps[:hot] < mid))]
    cool = T[hot + int(np.argmax(eps[hot:] > mid))]
    expected_heat, _ = hysteresis.loop_midpoints_C(rig.true_wire, sigma)
    assert heat == pytest.approx(expected_heat, abs=0.15)  # 49.93 °C
    assert cool == pytest.approx(37.0 + (sigma - 135.0) / 8.0, abs=0.15)  # Brinson: 45.13 °C
    assert heat - cool == pytest.approx(4.81, abs=0.2)


def test_a_load_below_the_detwinning_band_leaves_it_recovered() -> None:
    rig = replace(RigParams(), load=LoadParams(sigma_MPa=90.0))  # below sigma_s^cr = 100 MPa
    block = _heat_then_cool(rig)
    eps = _encoder_strain(block, rig)
    hot = int(np.argmax(block.T_true_C[:, 0]))
    assert np.max(eps[hot:]) < 90.0 / rig.true_wire.E_M_MPa + 1e-4  # elastic only, 1.8e-3


def _simulate(tmp_path: Path, traj: dict[str, object], *args: str) -> pd.DataFrame:
    path, out = tmp_path / "traj.json", tmp_path / "run.csv"
    path.write_text(json.dumps(traj))
    p = subprocess.run(
        [sys.executable, "-m", "smalab.backend.cli", "simulate", str(path), "--csv", str(out), *args],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 0, p.stderr
    return pd.read_csv(out)


def test_simulate_with_a_load_straightens_the_wire_it_cools(tmp_path: Path) -> None:
    # smalab simulate --load: heated to 80 °C, then cooled along (a little slower than) passive
    # cooling: under 200 MPa the encoder's strain rises again as the load detwins the wire.
    down = np.arange(0.0, 101.0, 10.0)
    cycle = {
        "kind": "table",
        "t_s": [0.0, 60.0, *(80.0 + down).tolist()],
        "values": [30.0, 80.0, *(23.5 + 56.5 * np.exp(-0.04 * down)).tolist()],
    }
    d = _simulate(tmp_path, cycle, "--load", "200")
    eps = d["strain_measured"].to_numpy()
    low = int(np.argmin(eps))
    assert eps[low] < 0.005
    assert eps[-1] > 0.02  # straight again: eps_L + sigma / E_M = 0.0236


def test_simulate_with_a_load_follows_a_strain_that_falls_then_rises(tmp_path: Path) -> None:
    # The one-way check (backend/one_way.py) accepts a rising strain under 200 MPa: the load
    # straightens the wire once it is cooled into the detwinning band (below 49.5 °C). The
    # strain reference follows the wire's branch (backend/strain_reference.py): the heating law
    # on the fall, the band on the rise, the 10 s hold cooling from one to the other.
    up_again = {
        "kind": "table",
        "variable": "strain",
        "t_s": [0, 80, 90, 190],
        "values": [0.015, 0.006, 0.006, 0.015],
    }
    d = _simulate(tmp_path, up_again, "--load", "200")
    t, eps, T = d["t_traj_s"].to_numpy(), d["strain_measured"].to_numpy(), d["T_meas_C"].to_numpy()
    ref = np.interp(np.floor(t / 2.0) * 2.0, up_again["t_s"], up_again["values"])  # the 2 s samples
    assert np.min(eps) < 0.0065  # it followed the fall
    rise = t >= 90.0
    assert np.max(T[rise]) < 49.5  # in the detwinning band
    assert eps[-1] > 0.0145  # straightened again as asked (0.015)
    assert np.sqrt(np.mean((ref[rise] - eps[rise]) ** 2)) < 2e-3  # 9.1e-4 measured (seed 0, paper's)
