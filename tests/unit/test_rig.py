"""The simulated rig: RTD lag, noise and quantisation, determinism, encoder, loads."""

import math
from dataclasses import replace

import numpy as np
import pytest

from smalab.sim import constitutive, geometry
from smalab.sim.params import LoadParams, RigParams, RTDParams, WireParams
from smalab.sim.rig import SimRig, check_load, equilibrium_strain


def _hold(sim: SimRig, on_ticks: int, periods: int, per: int = 100) -> list:
    sw = np.zeros((per, sim.params.n_wires), dtype=bool)
    sw[:on_ticks] = True
    return [sim.step(sw) for _ in range(periods)]


def test_rtd_noise_sigma_default_and_settable() -> None:
    for sigma in (0.02, 0.1):
        sim = SimRig(RigParams(rtd=RTDParams(noise_C=sigma, lag_s=0.0, quant_C=0.0)), seed=1)
        blocks = _hold(sim, 0, 200)  # at ambient: reading - truth is the noise
        err = np.concatenate([b.T_meas_C[::10, 0] - b.T_true_C[::10, 0] for b in blocks])
        assert float(np.std(err)) == pytest.approx(sigma, rel=0.1)


def test_rtd_quantisation() -> None:
    sim = SimRig(RigParams(rtd=RTDParams(quant_C=0.05)), seed=2)
    readings = np.concatenate([b.T_meas_C[:, 0] for b in _hold(sim, 40, 50)])
    np.testing.assert_allclose(readings / 0.05, np.round(readings / 0.05), atol=1e-9)


def test_rtd_converts_at_50_hz_and_holds() -> None:
    sim = SimRig(RigParams(), seed=4)
    r = np.concatenate([b.T_meas_C[:, 0] for b in _hold(sim, 50, 5)])
    changes = np.flatnonzero(np.diff(r) != 0) + 1
    assert len(changes) > 0
    assert np.all(changes % 10 == 9)  # the reading changes only on conversion ticks


def test_rtd_first_order_lag() -> None:
    # With the wire heated and then switched off, the noiseless lagged reading
    # trails the wire's temperature by about lag_s.
    rig = RigParams(rtd=RTDParams(noise_C=0.0, quant_C=0.0, conversion_hz=500.0, lag_s=0.3))
    sim = SimRig(rig, seed=0)
    blocks = _hold(sim, 100, 50)  # heating at full power for 10 s
    T = np.concatenate([b.T_true_C[:, 0] for b in blocks])
    m = np.concatenate([b.T_meas_C[:, 0] for b in blocks])
    slope = (T[-1] - T[-501]) / 1.0  # °C/s over the last second
    assert (T[-1] - m[-1]) == pytest.approx(slope * 0.3, rel=0.05)


def test_deterministic_for_a_seed_and_block_size_independent() -> None:
    a = SimRig(RigParams(), seed=7)
    b = SimRig(RigParams(), seed=7)
    sw = np.zeros((100, 1), dtype=bool)
    sw[:37] = True
    ra = np.concatenate([a.step(sw).T_meas_C for _ in range(20)])
    rb = np.concatenate([b.step(sw[i : i + 1]).T_meas_C for _ in range(20) for i in range(100)])
    np.testing.assert_allclose(ra, rb, atol=1e-9)
    c = SimRig(RigParams(), seed=8)
    rc = np.concatenate([c.step(sw).T_meas_C for _ in range(20)])
    assert not np.allclose(ra, rc)


def test_encoder_measures_the_true_wire() -> None:
    true_wire = WireParams().shifted(1.5)
    sim = SimRig(RigParams(true_wire=true_wire), seed=0)
    blocks = _hold(sim, 30, 400)  # x = 1.2 A^2: about 49 °C
    b = blocks[-1]
    eps_meas = geometry.measured_strain(b.encoder_counts[:, 0], sim.params.encoder, WireParams())
    eps_true = b.strain_true[:, 0]
    np.testing.assert_allclose(eps_meas, eps_true, atol=5e-5)
    # The true wire is one-way: heated from straight it shows the heating law at the hottest
    # temperature so far (the PWM ripple's peaks), not at the temperature now.
    hottest = np.maximum.accumulate(np.concatenate([x.T_true_C[:, 0] for x in blocks]))[-len(eps_true) :]
    np.testing.assert_allclose(eps_true, constitutive.strain(hottest, 0.0, true_wire), rtol=0, atol=1e-12)
    # and the model (nominal wire) would predict more recovery than the shifted wire shows
    eps_model = constitutive.strain(b.T_true_C[:, 0], 0.0, WireParams())
    assert float(np.mean(eps_true - eps_model)) > 5e-4


def test_spring_load_raises_stress_as_the_wire_recovers() -> None:
    wire = WireParams()
    load = LoadParams(kind="spring", sigma_MPa=10.0, stiffness_MPa=2000.0)
    T = np.array([30.0, 50.0, 60.0, 80.0])
    eps = equilibrium_strain(T, load, wire)
    sigma = 10.0 + 2000.0 * (0.0195 - eps)
    np.testing.assert_allclose(constitutive.strain(T, sigma, wire), eps, atol=1e-10)
    # a stiffer spring holds the wire back: more strain left at the same temperature
    softer = equilibrium_strain(T, replace(load, stiffness_MPa=100.0), wire)
    assert np.all(eps[1:] > softer[1:])


def test_spring_too_stiff_is_refused() -> None:
    with pytest.raises(ValueError, match="too stiff"):
        check_load(LoadParams(kind="spring", stiffness_MPa=1e5), WireParams())


def test_several_wires_heat_independently() -> None:
    sim = SimRig(RigParams(n_wires=3), seed=0)
    sw = np.zeros((100, 3), dtype=bool)
    sw[0:20, 0] = True
    sw[20:60, 1] = True  # wire 2 stays off
    for _ in range(500):
        b = sim.step(sw)
    T = b.T_true_C.mean(axis=0)
    assert T[1] > T[0] > T[2]
    assert T[2] == pytest.approx(22.0)


def test_bad_settings_refused() -> None:
    with pytest.raises(ValueError, match="noise"):
        RTDParams(noise_C=math.nan)
    with pytest.raises(ValueError, match="A_f_C"):
        WireParams(A_s_C=60.0, A_f_C=50.0)
    with pytest.raises(ValueError, match="n_wires"):
        RigParams(n_wires=0)


def test_antagonistic_pair_bends_toward_the_heated_wire() -> None:
    from smalab.sim.joint import joint_curvature

    w = WireParams()
    straight = 1 / 1.37 - 2 * 0.0195 / 0.05334  # Eq. 1 at eps_L: about 0
    assert float(joint_curvature(25.0, 25.0, w, w)) == pytest.approx(0.0, abs=1e-12)
    hot_a = float(joint_curvature(80.0, 25.0, w, w))
    hot_b = float(joint_curvature(25.0, 80.0, w, w))
    assert hot_a == pytest.approx(-hot_b)
    # austenite (E_A) against martensite (E_M): most of the way to the arc 1/r0
    xi = math.exp(math.log(100) / 25 * (39.5 - 80.0))
    k_free = 1 / 1.37 - 2 * 0.0195 * xi / 0.05334
    E_hot = 104_310 + xi * (48_690 - 104_310)
    expected = (E_hot * k_free + 48_690 * (-straight)) / (E_hot + 48_690)
    assert hot_a == pytest.approx(expected)
    assert 0.6 / 1.37 < hot_a < 1 / 1.37
