"""The antagonistic joint with hysteretic wires (sim/joint_model.py, joint_plant.py, joint_sensing.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smalab.backend.control.joint import JointState as RuleState
from smalab.backend.control.joint import SwitchRule, heated_side, joint_step
from smalab.sim import joint_model, joint_plant, joint_sensing
from smalab.sim.joint_model import JointParams

P = JointParams()


def heat(
    state: joint_model.JointState, temps: np.ndarray, side: int, other_C: float = 22.0
) -> joint_model.JointState:
    for T in temps:
        Ta, Tb = (float(T), other_C) if side == 0 else (other_C, float(T))
        state = joint_model.equilibrium(state, Ta, Tb, P)
    return state


def test_geometry_keeps_both_wires_between_arc_and_straight() -> None:
    lo, hi = P.range_deg
    assert hi == pytest.approx(-lo)
    assert hi == pytest.approx(math.degrees(2.1 / (2 * 1.37)))  # l / (2 r0) = 43.9°
    eps_a, eps_b = P.strains(math.radians(hi))
    assert eps_a == pytest.approx(0.0, abs=1e-12)  # wire a at its arc
    assert eps_b == pytest.approx(0.05334 / (2 * 1.37))  # wire b straight (Eq. 1)
    # 0.5° of joint angle is about 1.1e-4 strain (the figure)
    assert P.strain_per_rad(P.wire_a) * math.radians(0.5) == pytest.approx(1.1e-4, rel=0.02)


def test_assembled_joint_rests_at_zero_and_cold_wires_do_not_move_it() -> None:
    s = heat(joint_model.assembled(P), np.linspace(22.0, 36.0, 15), 0)
    assert s.angle_deg == pytest.approx(0.0, abs=1e-9)
    assert abs(s.sigma_a_MPa) < 1e-6


def test_heating_one_wire_bends_the_joint_toward_it_and_deforms_the_other() -> None:
    s0 = joint_model.assembled(P)
    s = heat(s0, np.arange(22.0, 80.5, 0.5), 0)
    assert 30.0 < s.angle_deg < P.range_deg[1]
    assert s.wire_a.xi < 0.01  # austenite
    assert s.wire_b.xi_S > s0.wire_b.xi_S + 0.2  # the cold one was detwinned (deformed)
    sigma_lo, sigma_hi = P.wire_b.sigma_s_cr_MPa, P.wire_b.sigma_f_cr_MPa
    assert sigma_lo < s.sigma_b_MPa < sigma_hi  # it yields in Brinson's detwinning band
    b = heat(s0, np.arange(22.0, 80.5, 0.5), 1)
    assert b.angle_deg == pytest.approx(-s.angle_deg, abs=1e-6)  # symmetric pair


def test_austenite_is_stiffer_and_cooling_keeps_most_of_the_bend() -> None:
    s = heat(joint_model.assembled(P), np.arange(22.0, 80.5, 0.5), 0)
    assert P.wire_a.E_A_MPa / P.wire_a.E_M_MPa == pytest.approx(2.14, abs=0.01)  # "1.5-2x" (Table 1: 2.1)
    bent = s.angle_deg
    s = heat(s, np.arange(80.0, 21.5, -0.5), 0)  # wire a back to martensite
    assert s.wire_a.xi > 0.99
    assert 0.8 * bent < s.angle_deg < bent  # one-way: it keeps most of its shape
    s = heat(s, np.arange(22.0, 80.5, 0.5), 1)  # the antagonist bends it back past zero
    assert s.angle_deg < -30.0


def test_an_external_moment_moves_the_joint_and_is_sensed_back() -> None:
    s = heat(joint_model.assembled(P), np.arange(22.0, 60.5, 0.5), 0)
    est = s
    for M in np.linspace(0.0, -1.5, 16):
        s = joint_model.equilibrium(s, 60.0, 22.0, P, float(M))
        q = 2 * math.pi / 4096
        measured = round(s.angle_rad / q) * q
        e = joint_sensing.estimate_moment(est, 60.0, 22.0, measured, P)
        est = e.state
        assert e.uncertainty_Nmm > 0
        assert e.moment_Nmm == pytest.approx(float(M), abs=max(4 * e.uncertainty_Nmm, 0.01))


def test_plant_heats_through_the_thermal_model_and_reads_the_encoder() -> None:
    sim = joint_plant.JointSim(joint_plant.JointRig(), seed=3)
    sw = np.zeros((100, 2), dtype=bool)
    sw[:60, 0] = True  # 60 % duty on wire a
    energy = np.zeros(2)
    for _ in range(400):
        b = sim.step(sw)
        energy += b.energy_J
    assert b.T_true_C[-1, 0] > 60.0 and b.T_true_C[-1, 1] == pytest.approx(22.0)
    assert b.angle_true_rad > math.radians(30.0)
    assert abs(b.angle_meas_rad - b.angle_true_rad) <= math.pi / 4096 + 1e-12
    assert energy[0] == pytest.approx(400 * 60 * 0.002 * 4.0 * 0.35)  # I^2 R t, J
    assert energy[1] == 0.0


def test_early_switch_rule_hands_over_sooner() -> None:
    mf = (28.0, 28.0)
    paper, early = SwitchRule(), SwitchRule(early_C=36.0)
    assert paper.thresholds_C(mf) == mf and early.thresholds_C(mf) == (36.0, 36.0)
    assert SwitchRule(early_C=20.0).threshold_C(28.0) == 28.0  # never later than the paper's
    s = joint_step(RuleState(), 0, (22.0, 22.0), mf)
    held = joint_step(s, 1, (33.0, 22.0), paper.thresholds_C(mf))
    assert heated_side(held) is None  # the paper waits for M_f
    assert heated_side(joint_step(s, 1, (33.0, 22.0), early.thresholds_C(mf))) == 1
