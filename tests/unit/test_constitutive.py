"""Tanaka (Eqs. 3-5, 7) and Liang-Rogers (Eq. 6), forward and inverse."""

import math

import numpy as np
import pytest

from smalab.sim import constitutive as cm
from smalab.sim.params import WireParams

WIRE = WireParams()
LR = WireParams(law="liang_rogers")


def test_tanaka_fraction_by_hand() -> None:
    a_A = math.log(100) / 25.0  # 0.18421 1/°C
    assert cm.tanaka_a_A(WIRE) == pytest.approx(a_A)
    assert cm.martensite_fraction(39.5, 0.0, WIRE) == pytest.approx(1.0)
    assert cm.martensite_fraction(30.0, 0.0, WIRE) == pytest.approx(1.0)  # clipped
    assert cm.martensite_fraction(64.5, 0.0, WIRE) == pytest.approx(0.01)
    assert cm.martensite_fraction(50.0, 0.0, WIRE) == pytest.approx(math.exp(a_A * (39.5 - 50.0)))
    # Stress raises the transformation: sigma / C_A = 30 MPa / 30 MPa/°C = 1 °C.
    assert cm.martensite_fraction(51.0, 30.0, WIRE) == pytest.approx(math.exp(a_A * (39.5 - 50.0)))


def test_liang_rogers_fraction_by_hand() -> None:
    assert cm.martensite_fraction(39.5, 0.0, LR) == pytest.approx(1.0)
    assert cm.martensite_fraction(52.0, 0.0, LR) == pytest.approx(0.5)
    assert cm.martensite_fraction(64.5, 0.0, LR) == pytest.approx(0.0, abs=1e-15)
    assert cm.martensite_fraction(70.0, 0.0, LR) == pytest.approx(0.0, abs=1e-15)
    a_A = math.pi / 25
    assert cm.martensite_fraction(45.0, 0.0, LR) == pytest.approx(0.5 * (math.cos(a_A * 5.5) + 1))
    assert cm.martensite_fraction(46.0, 30.0, LR) == pytest.approx(0.5 * (math.cos(a_A * 5.5) + 1))


def test_modulus_and_omega() -> None:
    assert cm.modulus(1.0, WIRE) == pytest.approx(48_690.0)
    assert cm.modulus(0.0, WIRE) == pytest.approx(104_310.0)
    assert cm.modulus(0.5, WIRE) == pytest.approx((48_690 + 104_310) / 2)
    assert cm.transformation_tensor(1.0, WIRE) == pytest.approx(-0.0195 * 48_690.0)


def test_constant_stress_strain_is_eps_L_times_xi() -> None:
    T = np.linspace(20, 90, 71)
    xi = cm.martensite_fraction(T, 0.0, WIRE)
    np.testing.assert_allclose(cm.strain(T, 0.0, WIRE), 0.0195 * xi)
    # eps - eps0 = eps_L (xi - xi0) between any two temperatures
    e = cm.strain(T, 0.0, WIRE)
    assert e[40] - e[10] == pytest.approx(0.0195 * (xi[40] - xi[10]))


def test_eq3_holds_with_elastic_part() -> None:
    # sigma - sigma0 = E (eps - eps0) + Omega (xi - xi0) with (eps0, xi0) = (eps_L, 1)
    T, sigma = 55.0, 40.0
    xi = float(cm.martensite_fraction(T, sigma, WIRE))
    eps = float(cm.strain(T, sigma, WIRE))
    E = float(cm.modulus(xi, WIRE))
    omega = float(cm.transformation_tensor(xi, WIRE))
    assert sigma - 0.0 == pytest.approx(E * (eps - 0.0195) + omega * (xi - 1.0))


@pytest.mark.parametrize("wire", [WIRE, LR], ids=["tanaka", "liang_rogers"])
def test_inverse_round_trip_at_reference_stress(wire: WireParams) -> None:
    T = np.linspace(40.0, 85.0 if wire.law == "tanaka" else 64.0, 60)
    eps = cm.strain(T, 0.0, wire)
    np.testing.assert_allclose(cm.temperature_for_strain(eps, 0.0, wire), T, atol=1e-9)


@pytest.mark.parametrize("wire", [WIRE, LR], ids=["tanaka", "liang_rogers"])
def test_inverse_round_trip_under_load(wire: WireParams) -> None:
    T = np.linspace(42.0, 80.0 if wire.law == "tanaka" else 64.0, 40)
    eps = cm.strain(T, 60.0, wire)
    np.testing.assert_allclose(cm.temperature_for_strain(eps, 60.0, wire), T, atol=1e-6)


def test_inverse_edges() -> None:
    # straight (xi = 1): the start of the transformation; fully recovered: unreachable.
    assert cm.temperature_for_strain(0.0195, 0.0, WIRE) == pytest.approx(39.5)
    assert math.isinf(float(cm.temperature_for_strain(0.0, 0.0, WIRE)))


@pytest.mark.parametrize("wire", [WIRE, LR], ids=["tanaka", "liang_rogers"])
def test_stress_from_strain_and_temperature(wire: WireParams) -> None:
    T = np.array([45.0, 50.0, 55.0, 60.0])
    sigma = np.array([0.0, 20.0, 80.0, 150.0])
    eps = cm.strain(T, sigma, wire)
    np.testing.assert_allclose(cm.stress_for_strain(eps, T, wire), sigma, atol=1e-6)
