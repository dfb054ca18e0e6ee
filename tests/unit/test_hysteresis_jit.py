"""The compiled wire (sim/hysteresis_jit.py) is the scalar law (sim/hysteresis.py), tick by tick."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smalab.sim import hysteresis
from smalab.sim import hysteresis_jit as hj
from smalab.sim.hysteresis import STRAIGHT, WireState
from smalab.sim.params import LoadParams, WireParams

WIRES = [WireParams(), WireParams(law="liang_rogers")]
IDS = ["tanaka", "liang_rogers"]


def _path(rng: np.random.Generator, n: int) -> np.ndarray:
    """A random walk in temperature with turns, 15..95 °C: heating, cooling, partial cycles."""
    steps = rng.normal(0.0, 1.5, n) + np.repeat(rng.choice([-0.8, 0.8], n // 50 + 1), 50)[:n]
    return np.clip(50.0 + np.cumsum(steps), 15.0, 95.0)


@pytest.mark.parametrize("wire", WIRES, ids=IDS)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_respond_is_the_scalar_law_over_random_temperature_and_stress_paths(
    wire: WireParams, seed: int
) -> None:
    rng = np.random.default_rng(seed)
    temps = _path(rng, 3000)
    sigmas = np.clip(np.cumsum(rng.normal(0.0, 8.0, temps.size)), -150.0, 260.0)
    w = hj.wire_vector(wire)
    scalar = STRAIGHT
    xi, xi_S, xi_A0, xi_M0 = 1.0, 1.0, 1.0, 1.0
    for T, s in zip(temps.tolist(), sigmas.tolist(), strict=True):
        scalar = hysteresis.respond(scalar, T, s, wire)
        xi, xi_S, xi_A0, xi_M0, _, _ = hj.respond(xi, xi_S, xi_A0, xi_M0, T, s, w, -math.inf, math.inf)
        assert (xi, xi_S, xi_A0, xi_M0) == pytest.approx(
            (scalar.xi, scalar.xi_S, scalar.xi_A0, scalar.xi_M0), abs=1e-12
        )
        assert hj.strain(xi, xi_S, s, w) == pytest.approx(hysteresis.strain(scalar, s, wire), abs=1e-12)


@pytest.mark.parametrize("wire", WIRES, ids=IDS)
@pytest.mark.parametrize("sigma", [0.0, 90.0, 140.0, 200.0])
def test_the_per_tick_loop_with_its_shortcuts_is_the_scalar_law(wire: WireParams, sigma: float) -> None:
    # wire_ticks skips evaluations whose outcome is known (heat_mark, cool_mark): still the law.
    rng = np.random.default_rng(int(sigma))
    temps = np.concatenate([[22.0], _path(rng, 6000)])  # from the cold start
    start = hysteresis.assembled(0.6 * wire.eps_L, wire)
    state = np.array([[start.xi, start.xi_S, start.xi_A0, start.xi_M0], [1.0, 1.0, 1.0, 1.0]])
    T = np.stack([temps, np.concatenate([[22.0], temps[:0:-1]])], axis=1)
    eps = hj.wire_ticks(T, state, hj.load_vector(LoadParams(sigma_MPa=sigma)), hj.wire_vector(wire))
    for j, s0 in enumerate((start, STRAIGHT)):
        expected, s = [], s0
        for t in T[:, j].tolist():
            e, s = hysteresis.strain_at(s, t, sigma, wire)
            expected.append(e)
        np.testing.assert_allclose(eps[:, j], expected, rtol=0, atol=1e-12)
        np.testing.assert_allclose(state[j], [s.xi, s.xi_S, s.xi_A0, s.xi_M0], rtol=0, atol=1e-12)
    assert np.ptp(eps) > 0.5 * wire.eps_L  # the paths did transform
    assert np.min(T) < wire.M_f_C and np.max(T) > wire.A_f_C


@pytest.mark.parametrize("wire", WIRES, ids=IDS)
def test_a_spring_is_its_equilibrium_with_the_hysteretic_wire(wire: WireParams) -> None:
    load = LoadParams(kind="spring", sigma_MPa=90.0, stiffness_MPa=800.0)
    temps = _path(np.random.default_rng(5), 3000)
    state = np.ones((1, 4))
    eps = hj.wire_ticks(temps[:, None], state, hj.load_vector(load), hj.wire_vector(wire))[:, 0]
    # The scalar law, iterated as the compiled tick does, from the same states.
    s = STRAIGHT
    for k, T in enumerate(temps.tolist()):
        prev = s
        e, s = hysteresis.strain_at(prev, T, load.sigma_MPa, wire)
        for _ in range(hj.SPRING_ITERATIONS):
            sigma = load.sigma_MPa + load.stiffness_MPa * (wire.eps_L - e)
            e, s = hysteresis.strain_at(prev, T, sigma, wire)
        assert eps[k] == pytest.approx(e, abs=1e-12)
        # and it is the spring's equilibrium (to the contraction's rounding)
        sigma = load.sigma_MPa + load.stiffness_MPa * (wire.eps_L - eps[k])
        assert hysteresis.strain(hysteresis.respond(prev, T, sigma, wire), sigma, wire) == pytest.approx(
            eps[k], abs=1e-9
        )
    assert isinstance(s, WireState)
