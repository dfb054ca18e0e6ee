"""Eqs. 11/12 by hand, and the simulated plant against them (SPEC's checks)."""

import math

import numpy as np
import pytest

from smalab.sim import thermal
from smalab.sim.params import RigParams, RTDParams, ThermalParams
from smalab.sim.rig import SimRig

TH = ThermalParams()
AMB = 22.0


def a1_by_hand(x: float) -> float:
    return 7.99 * math.exp(-5.417 * x) + 3.413 * math.exp(-0.112 * x)


def test_eq12_by_hand() -> None:
    for x in (0.0, 0.25, 1.0, 2.0, 4.0):
        assert thermal.a1(x, TH) == pytest.approx(a1_by_hand(x))
    # x = 1 A^2: a1 = 3.0872, dT = a1 / 0.047 * 0.35 * 1 = 22.99 °C
    assert thermal.steady_rise(1.0, TH) == pytest.approx(a1_by_hand(1.0) / 0.047 * 0.35)
    assert thermal.steady_rise(1.0, TH) == pytest.approx(22.99, abs=0.01)


def test_power_for_rise_inverts_eq11() -> None:
    x = np.linspace(0.05, 4.0, 30)
    np.testing.assert_allclose(thermal.power_for_rise(thermal.steady_rise(x, TH), TH, 4.0), x, atol=1e-9)
    for xi in x:
        assert thermal.power_for_rise_fast(float(thermal.steady_rise(xi, TH)), TH, 4.0) == pytest.approx(
            xi, abs=2e-4
        )


def _run_open_loop(x: float, period_ms: int, seconds: float) -> tuple[np.ndarray, float]:
    """Open-loop PWM with power parameter x; returns T_true per tick and the exact x."""
    rig = RigParams(rtd=RTDParams(noise_C=0.02))
    sim = SimRig(rig, seed=3)
    per = period_ms // 2
    on = round(x / 4.0 * per)
    sw = np.zeros((per, 1), dtype=bool)
    sw[:on] = True
    n = math.ceil(seconds / (period_ms / 1000))
    temps = np.concatenate([sim.step(sw).T_true_C[:, 0] for _ in range(n)])
    return temps, on / per * 4.0


@pytest.mark.parametrize("x", [0.25, 0.5, 1.0, 2.0, 3.0, 4.0])
def test_steady_state_within_5_percent_of_eq11(x: float) -> None:
    temps, x_exact = _run_open_loop(x, 200, 300.0)  # 14 time constants
    rise = float(np.mean(temps[-5000:])) - AMB
    assert rise == pytest.approx(float(thermal.steady_rise(x_exact, TH)), rel=0.05)


@pytest.mark.parametrize("period_ms", [50, 100, 200, 250, 500])
def test_steady_state_same_for_periods_50_to_500_ms(period_ms: int) -> None:
    # 40 % duty (x = 1.6 A^2, whole ticks at every period); only the duty matters.
    temps, x_exact = _run_open_loop(1.6, period_ms, 300.0)
    assert x_exact == pytest.approx(1.6)
    rise = float(np.mean(temps[-5000:])) - AMB
    assert rise == pytest.approx(float(thermal.steady_rise(1.6, TH)), rel=0.02)


@pytest.mark.parametrize("x", [0.5, 1.0, 2.0, 3.0])
def test_step_response_is_first_order_with_time_constant_1_over_a2(x: float) -> None:
    temps, x_exact = _run_open_loop(x, 200, 400.0)
    final = float(np.mean(temps[-5000:])) - AMB
    tau_ticks = round((1 / 0.047) / 0.002)
    # the period-mean around t = 1/a2 (PWM ripple averaged out)
    at_tau = float(np.mean(temps[tau_ticks - 50 : tau_ticks + 50])) - AMB
    assert at_tau / final == pytest.approx(1 - math.exp(-1), rel=0.10)
