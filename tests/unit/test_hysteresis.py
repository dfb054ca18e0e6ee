"""The one-way wire with hysteresis (sim/hysteresis.py): issue 11, section 1's checks."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from smalab.backend.rigfile import RigFileError, load_rig_file, parse_rig_file
from smalab.sim import constitutive, hysteresis
from smalab.sim.hysteresis import STRAIGHT, WireState
from smalab.sim.params import WireParams

TANAKA = WireParams()
LR = WireParams(law="liang_rogers")
ROOT = Path(__file__).resolve().parents[2]


def cycle(
    state: WireState, temps: np.ndarray, sigma: float, wire: WireParams
) -> tuple[list[float], WireState]:
    strains = []
    for T in temps:
        eps, state = hysteresis.strain_at(state, float(T), sigma, wire)
        strains.append(eps)
    return strains, state


@pytest.mark.parametrize("wire", [TANAKA, LR], ids=["tanaka", "liang_rogers"])
@pytest.mark.parametrize("sigma", [0.0, 50.0, 150.0])
def test_heating_a_straightened_wire_follows_the_papers_law(wire: WireParams, sigma: float) -> None:
    temps = np.linspace(22.0, 90.0, 69)
    strains, _ = cycle(STRAIGHT, temps, sigma, wire)
    np.testing.assert_allclose(strains, constitutive.strain(temps, sigma, wire), rtol=0, atol=1e-12)


@pytest.mark.parametrize("wire", [TANAKA, LR], ids=["tanaka", "liang_rogers"])
def test_no_load_cycle_recovers_the_arc_and_stays_there(wire: WireParams) -> None:
    up = np.linspace(22.0, 85.0, 64)
    hot, state = cycle(STRAIGHT, up, 0.0, wire)
    assert hot[0] == pytest.approx(wire.eps_L)
    assert hot[-1] < 2e-5  # the arc (eps = 0) to within 0.1 % of eps_L
    cold, state = cycle(state, up[::-1], 0.0, wire)
    assert max(cold) < 2e-5  # one-way: no stress, no shape change on cooling
    assert state.xi > 0.99  # but it is martensite again (below M_f)
    assert state.xi_S < 2e-3  # twinned


def test_under_a_constant_load_it_straightens_on_cooling() -> None:
    sigma = 200.0  # above sigma_f^cr (170 MPa): detwins completely
    up = np.linspace(22.0, 85.0, 64)
    hot, state = cycle(STRAIGHT, up, sigma, TANAKA)
    assert hot[-1] < 0.1 * TANAKA.eps_L  # near the arc (plus the elastic sigma / E_A)
    cold, state = cycle(state, up[::-1], sigma, TANAKA)
    assert state.xi_S == pytest.approx(1.0)
    assert cold[-1] == pytest.approx(TANAKA.eps_L + sigma / TANAKA.E_M_MPa, rel=1e-9)


def test_a_load_below_the_critical_stress_does_not_straighten_it() -> None:
    up = np.linspace(22.0, 85.0, 64)
    _, state = cycle(STRAIGHT, up, 0.0, TANAKA)
    cold, state = cycle(state, up[::-1], 0.9 * TANAKA.sigma_s_cr_MPa, TANAKA)
    assert state.xi_S < 2e-3
    assert cold[-1] < 2e-3  # elastic only: 90 MPa / E_M = 1.8e-3


def _crossing(temps: np.ndarray, values: list[float], level: float) -> float:
    v = np.asarray(values)
    i = int(np.flatnonzero(np.diff(np.sign(v - level)) != 0)[0])
    return float(temps[i] + (level - v[i]) * (temps[i + 1] - temps[i]) / (v[i + 1] - v[i]))


@pytest.mark.parametrize("wire", [TANAKA, LR], ids=["tanaka", "liang_rogers"])
def test_the_no_load_loop_has_the_chosen_width(wire: WireParams) -> None:
    up = np.linspace(15.0, 95.0, 8001)
    xi_up, xi_down = [], []
    state = STRAIGHT
    for T in up:
        state = hysteresis.respond(state, float(T), 0.0, wire)
        xi_up.append(state.xi)
    for T in up[::-1]:
        state = hysteresis.respond(state, float(T), 0.0, wire)
        xi_down.append(state.xi)
    heat, cool = _crossing(up, xi_up, 0.5), _crossing(up[::-1], xi_down, 0.5)
    # by hand: Tanaka heating xi = 1/2 at A_s + ln 2 / a_A, cooling at M_s - ln 2 / a_M
    if wire.law == "tanaka":
        expected = (39.5 + 25 * math.log(2) / math.log(100), 37.0 - 9 * math.log(2) / math.log(100))
    else:
        expected = ((39.5 + 64.5) / 2, (37.0 + 28.0) / 2)
    assert (heat, cool) == pytest.approx(expected, abs=0.02)
    assert hysteresis.loop_midpoints_C(wire) == pytest.approx(expected)
    assert heat - cool == pytest.approx({"tanaka": 7.62, "liang_rogers": 19.5}[wire.law], abs=0.02)


def test_the_strain_loop_under_load_has_the_width_of_its_laws() -> None:
    sigma = 200.0
    up = np.linspace(22.0, 85.0, 6301)
    heating, state = cycle(STRAIGHT, up, sigma, TANAKA)
    cooling, _ = cycle(state, up[::-1], sigma, TANAKA)
    mid = 0.5 * TANAKA.eps_L + sigma / hysteresis.modulus(0.5, TANAKA)
    heat, cool = _crossing(up, heating, mid), _crossing(up[::-1], cooling, mid)
    assert heat == pytest.approx(hysteresis.loop_midpoints_C(TANAKA, sigma)[0], abs=0.02)
    # Brinson: stress-induced martensite half-way where sigma = (s_s + s_f)/2 + C_M (T - M_s)
    assert cool == pytest.approx(37.0 + (200.0 - 135.0) / 8.0, abs=0.02)
    assert heat - cool == pytest.approx(4.81, abs=0.02)


@pytest.mark.parametrize("wire", [TANAKA, LR], ids=["tanaka", "liang_rogers"])
def test_partial_cycles_stay_inside_the_outer_loop(wire: WireParams) -> None:
    turns = [46.0, 34.0, 50.0, 31.0, 44.0, 39.0, 55.0, 30.0, 48.0, 25.0, 90.0, 22.0]
    state, T_prev = STRAIGHT, 22.0
    seen = []
    for T_turn in turns:
        for T in np.linspace(T_prev, T_turn, 200)[1:]:
            state = hysteresis.respond(state, float(T), 0.0, wire)
            upper = hysteresis.heating_fraction(float(T), 0.0, wire)  # outer heating branch
            lower = hysteresis.cooling_fraction(float(T), wire)  # outer cooling branch
            assert lower - 1e-12 <= state.xi <= upper + 1e-12, (T_turn, T, state)
            seen.append(state.xi)
        T_prev = T_turn
    assert min(seen) < 1e-3 and max(seen) > 0.99  # the outer loop was reached as well


def test_a_partial_cycle_returns_to_where_it_turned() -> None:
    state = STRAIGHT
    for T in np.linspace(22.0, 48.0, 100):
        state = hysteresis.respond(state, float(T), 0.0, TANAKA)
    turned = state.xi
    for T in np.linspace(48.0, 40.0, 50):  # above M_s: nothing transforms back
        state = hysteresis.respond(state, float(T), 0.0, TANAKA)
    assert state.xi == turned
    for T in np.linspace(40.0, 48.0, 50):  # reheating does nothing until 48 °C again
        state = hysteresis.respond(state, float(T), 0.0, TANAKA)
        assert state.xi == pytest.approx(turned, abs=1e-12)
    state = hysteresis.respond(state, 50.0, 0.0, TANAKA)
    assert state.xi == pytest.approx(
        hysteresis.heating_fraction(50.0, 0.0, TANAKA)
    )  # back on the outer branch


def test_scalar_law_is_the_constitutive_law() -> None:
    for wire in (TANAKA, LR):
        for T in np.linspace(20.0, 90.0, 36):
            for s in (0.0, 100.0):
                assert hysteresis.heating_fraction(float(T), s, wire) == pytest.approx(
                    float(constitutive.martensite_fraction(T, s, wire)), abs=1e-14
                )


def test_wire_parameters_are_validated() -> None:
    with pytest.raises(ValueError, match="M_s_C"):
        WireParams(M_s_C=30.0, M_f_C=30.0)
    with pytest.raises(ValueError, match="sigma_s_cr_MPa"):
        replace(WireParams(), sigma_s_cr_MPa=200.0)
    assert WireParams().shifted(5.0).M_s_C == pytest.approx(42.0)


def test_rig_file_reads_and_refuses_the_new_parameters() -> None:
    f = parse_rig_file("[wire]\nM_s_C = 40.0\nM_f_C = 30.0\nC_M_MPa_per_C = 6.5\nsigma_s_cr_MPa = 90.0\n")
    w = f.wire.params()
    assert (w.M_s_C, w.M_f_C, w.C_M_MPa_per_C, w.sigma_s_cr_MPa, w.sigma_f_cr_MPa) == (
        40.0,
        30.0,
        6.5,
        90.0,
        170.0,
    )
    with pytest.raises(RigFileError, match="M_s_C"):
        parse_rig_file("[wire]\nM_s_C = 25.0\n")
    with pytest.raises(RigFileError, match="sigma_f_cr_MPa"):
        parse_rig_file("[wire]\nsigma_f_cr_MPa = 80.0\n")
    with pytest.raises(RigFileError, match="C_M_MPa_per_C"):
        parse_rig_file("[wire]\nC_M_MPa_per_C = 0\n")


def test_existing_rig_files_still_load() -> None:
    for path in sorted((ROOT / "rigs").glob("*.toml")):
        if "serial" in path.name or "s626" in path.name:
            continue  # their drivers need a device; the parse alone is checked below
        assert load_rig_file(path).model_wire.M_s_C > load_rig_file(path).model_wire.M_f_C
    for path in sorted((ROOT / "rigs").glob("*.toml")):
        parse_rig_file(path.read_text(), str(path))
