"""Eq. 9, Eq. 13 and each of the five rules of section 3.2, one at a time."""

import pytest

from smalab.backend.control.feedforward import Eq13, eq13_width_ms
from smalab.backend.control.paper import PaperGains, PaperState, paper_step

P = 200.0
AMB = 22.0


def ff(T_d: float) -> float:
    # Eq. 13 by hand: x = 0.05515 (T_d - 22) - 0.16978, dt_h = P x / I^2
    return P * (0.05515 * (T_d - AMB) - 0.16978) / 4.0


def step(state: PaperState, T_d: float, T: float, T_first: float | None = None, **g: float):
    return paper_step(
        state,
        PaperGains(**g),
        T_d_C=T_d,
        T_meas_C=T,
        T_first_C=T_d if T_first is None else T_first,
        ambient_C=AMB,
        current_A=2.0,
        period_ms=P,
    )


def test_eq13_by_hand() -> None:
    # T_d = 50 °C: x = 0.05515 * 28 - 0.16978 = 1.37442 A^2 -> 68.72 ms of 200 ms at 2 A
    assert eq13_width_ms(50.0, AMB, 2.0, P, Eq13()) == pytest.approx(68.721)
    assert eq13_width_ms(50.0, AMB, 2.0, P, Eq13()) == pytest.approx(ff(50.0))
    assert eq13_width_ms(23.0, AMB, 2.0, P, Eq13()) == 0.0  # below the line's zero


def test_eq9_terms_inside_the_band() -> None:
    # e = 0.05 °C, previous e = 0.04: de = 0.01 / 200 °C/ms
    s0 = PaperState(e_prev_C=0.04, integral_on=True, integral_Cms=10.0)
    _, t = step(s0, 50.0, 49.95)
    e = 0.05
    assert t.p_ms == pytest.approx(55 * e)
    assert t.d_ms == pytest.approx(45000 * 0.01 / 200)
    assert t.i_ms == pytest.approx(0.0001 * 50 * (10.0 + e * 200))
    assert t.t_ms == pytest.approx(700 * (e**2 + e**3))
    total = 55 * e + 45000 * 0.01 / 200 + 0.0001 * 50 * (10 + e * 200) + 700 * (e**2 + e**3) + ff(50)
    assert t.width_ms == pytest.approx(total)
    assert t.rule == "pid"


def test_rule1_integral_off_until_within_1C_of_first_value() -> None:
    s, t = step(PaperState(), 50.0, 48.5, T_first=50.0)
    assert not s.integral_on and s.integral_Cms == 0.0 and t.i_ms == 0.0
    s, t = step(s, 50.0, 49.2, T_first=50.0)
    assert s.integral_on and s.integral_Cms == pytest.approx(0.8 * 200)
    # once on, it stays on even when the error grows again
    s, _ = step(s, 55.0, 52.0, T_first=50.0)
    assert s.integral_on


def test_rule2_minimum_is_feed_forward() -> None:
    # a falling error (negative derivative) would pull below dt_h: clamped to dt_h
    s0 = PaperState(e_prev_C=1.5)
    _, t = step(s0, 50.0, 49.9)
    assert t.width_ms == pytest.approx(ff(50.0))
    assert t.rule == "clamp_min"


def test_rule3_maximum_is_feed_forward_plus_20ms() -> None:
    _, t = step(PaperState(e_prev_C=0.0), 50.0, 48.5)  # e = 1.5: P term alone is 82 ms
    assert t.width_ms == pytest.approx(ff(50.0) + 20.0)
    assert t.rule == "clamp_max"


def test_rule4_feed_forward_only_while_error_above_2C() -> None:
    _, t = step(PaperState(e_prev_C=0.0), 50.0, 47.9)
    assert t.width_ms == pytest.approx(ff(50.0))
    assert t.rule == "boost"


def test_rule5_overshoot_gives_a_fifth_of_feed_forward() -> None:
    _, t = step(PaperState(e_prev_C=0.0), 50.0, 50.05)
    assert t.width_ms == pytest.approx(0.2 * ff(50.0))
    assert t.rule == "overshoot"


def test_integral_anti_windup_holds_term_in_band() -> None:
    s = PaperState(integral_on=True, integral_Cms=1e9)
    s, t = step(s, 50.0, 49.9)
    assert t.i_ms == pytest.approx(20.0)
    assert s.integral_Cms == pytest.approx(20.0 / (0.0001 * 50))


def test_gains_refuse_nonsense() -> None:
    with pytest.raises(ValueError, match="finite"):
        PaperGains(kp=float("nan"))
    with pytest.raises(ValueError, match="overshoot_factor"):
        PaperGains(overshoot_factor=2.0)
