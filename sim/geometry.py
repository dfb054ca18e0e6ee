"""Wire geometry: strain <-> curvature (Eq. 1) and encoder angle <-> curvature (Eq. 2).

Curvature kappa = 1/r in 1/cm is used instead of r so that the straight wire
(r = inf) is the ordinary value kappa = 0. Angles in radians.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from smalab.sim.params import EncoderParams, WireParams

Array = NDArray[np.float64]


def bending_strain(radius_cm: ArrayLike, wire: WireParams) -> Array:
    """Eq. 1: outer-fibre strain of a straight wire bent to radius r: d / (2 r)."""
    return np.asarray(wire.d_cm / (2.0 * np.asarray(radius_cm, dtype=np.float64)))


def curvature_from_strain(eps: ArrayLike, wire: WireParams) -> Array:
    """Eq. 1 for the remembered arc: 1/r = 1/r0 - 2 eps / d (1/cm)."""
    return np.asarray(1.0 / wire.r0_cm - 2.0 * np.asarray(eps, dtype=np.float64) / wire.d_cm)


def strain_from_curvature(kappa_per_cm: ArrayLike, wire: WireParams) -> Array:
    """Eq. 1 inverted: eps = (d / 2) (1/r0 - kappa)."""
    return np.asarray(0.5 * wire.d_cm * (1.0 / wire.r0_cm - np.asarray(kappa_per_cm, dtype=np.float64)))


def curvature_from_angle(theta_rad: ArrayLike, enc: EncoderParams) -> Array:
    """Eq. 2 solved for the wire's curvature: the circle tangent at the clamp
    (centre (0, r)) through the pin (L cos theta + x, L sin theta + y):

        (L c + x)^2 + (L s + y - r)^2 = r^2
        =>  1/r = 2 (L s + y) / ((L c + x)^2 + (L s + y)^2)
    """
    th = np.asarray(theta_rad, dtype=np.float64)
    px = enc.L_cm * np.cos(th) + enc.x_cm
    py = enc.L_cm * np.sin(th) + enc.y_cm
    return np.asarray(2.0 * py / (px * px + py * py))


def angle_from_curvature(kappa_per_cm: ArrayLike, enc: EncoderParams) -> Array:
    """Eq. 2 solved for the encoder angle, on the branch through theta = 0.

    Multiplying Eq. 2 by kappa gives A cos(theta) + B sin(theta) = C with
    A = 2 L kappa x, B = 2 L (kappa y - 1), C = 2 y - kappa (L^2 + x^2 + y^2).
    """
    k = np.asarray(kappa_per_cm, dtype=np.float64)
    L, x, y = enc.L_cm, enc.x_cm, enc.y_cm
    A = 2.0 * L * k * x
    B = 2.0 * L * (k * y - 1.0)
    C = 2.0 * y - k * (L * L + x * x + y * y)
    ratio = np.clip(C / np.hypot(A, B), -1.0, 1.0)
    return np.asarray(np.arctan2(B, A) + np.arccos(ratio))


def quantise_angle(theta_rad: ArrayLike, enc: EncoderParams) -> NDArray[np.int64]:
    """The encoder's count for an angle (counts_per_rev per turn, rounded)."""
    th = np.asarray(theta_rad, dtype=np.float64)
    return np.asarray(np.rint(th * enc.counts_per_rev / (2.0 * np.pi)), dtype=np.int64)


def angle_from_counts(counts: ArrayLike, enc: EncoderParams) -> Array:
    """The angle (rad) an encoder count stands for."""
    return np.asarray(np.asarray(counts, dtype=np.float64) * (2.0 * np.pi / enc.counts_per_rev))


def measured_strain(counts: ArrayLike, enc: EncoderParams, wire: WireParams) -> Array:
    """Strain from an encoder count: Eq. 2 then Eq. 1."""
    return strain_from_curvature(curvature_from_angle(angle_from_counts(counts, enc), enc), wire)
