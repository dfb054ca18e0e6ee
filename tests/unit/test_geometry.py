"""Eq. 1 (strain <-> curvature) and Eq. 2 (encoder angle <-> curvature)."""

import math

import numpy as np
import pytest

from smalab.sim import geometry
from smalab.sim.params import EncoderParams, WireParams

WIRE = WireParams()
ENC = EncoderParams()


def test_eq1_bending_straight_wire_to_r0_gives_paper_strain() -> None:
    # d / (2 r0) = 0.05334 / 2.74 = 0.019467, the paper's "0.0195 (1.95 %)".
    assert geometry.bending_strain(1.37, WIRE) == pytest.approx(0.05334 / 2.74)
    assert geometry.bending_strain(1.37, WIRE) == pytest.approx(0.0195, rel=2e-3)


def test_eq1_arc_and_straight() -> None:
    assert geometry.curvature_from_strain(0.0, WIRE) == pytest.approx(1 / 1.37)
    # The strain that straightens the arc is d / (2 r0).
    assert geometry.curvature_from_strain(0.05334 / 2.74, WIRE) == pytest.approx(0.0, abs=1e-12)


def test_eq1_round_trip() -> None:
    eps = np.linspace(0, 0.0195, 50)
    back = geometry.strain_from_curvature(geometry.curvature_from_strain(eps, WIRE), WIRE)
    np.testing.assert_allclose(back, eps, atol=1e-15)


def test_eq2_by_hand() -> None:
    # theta = 30 deg, L = 1, x = 0.6, y = 0: pin at (cos30 + 0.6, sin30) = (1.46603, 0.5);
    # the circle through the clamp tangent to x has r = (px^2 + py^2) / (2 py).
    px, py = math.cos(math.pi / 6) + 0.6, 0.5
    r = (px**2 + py**2) / (2 * py)
    assert 1 / geometry.curvature_from_angle(math.pi / 6, ENC) == pytest.approx(r)
    # and that circle, centre (0, r), does pass through the pin: Eq. 2 itself.
    assert px**2 + (py - r) ** 2 == pytest.approx(r**2)


def test_eq2_straight_is_zero_angle() -> None:
    assert geometry.curvature_from_angle(0.0, ENC) == pytest.approx(0.0, abs=1e-15)
    assert geometry.angle_from_curvature(0.0, ENC) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("enc", [ENC, EncoderParams(L_cm=0.8, x_cm=0.9, y_cm=0.05)])
def test_eq2_round_trip(enc: EncoderParams) -> None:
    kappa = np.linspace(-0.05, 1 / 1.37, 200)
    theta = geometry.angle_from_curvature(kappa, enc)
    np.testing.assert_allclose(geometry.curvature_from_angle(theta, enc), kappa, atol=1e-12)
    # the branch is the one continuous with theta(0): monotone in kappa
    assert np.all(np.diff(theta) > 0)


def test_encoder_counts_resolution() -> None:
    theta = geometry.angle_from_curvature(geometry.curvature_from_strain(0.01, WIRE), ENC)
    counts = geometry.quantise_angle(theta, ENC)
    eps = geometry.measured_strain(counts, ENC, WIRE)
    # one count is 2 pi / 4096 rad; near here that is a few 1e-5 of strain
    assert abs(float(eps) - 0.01) < 5e-5
