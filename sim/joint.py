"""An antagonistic pair: two arc-annealed wires on opposite sides of one joint.

Both wires are clamped at the joint and forced to the joint's curvature.
Each pushes toward its own free curvature (its strain at temperature,
through Eq. 1) with a bending stiffness proportional to its modulus E(xi)
(Eq. 4; same diameter, so the same second moment of area). The moments
balance where

    kappa_joint = (E_a kappa_a + E_b kappa_b) / (E_a + E_b)

with wire b's curvature counted the other way. So a heated (austenitic,
stiffer) wire bends the joint most of the way to its arc against the cold
(martensitic, softer) one: the paper's reason to heat one side at a time
(section 1). Elastic only; the transformation's own stress dependence is
left out here. The joint with one-way, hysteretic wires (Brinson's split,
the mount that keeps both wires between arc and straight) is
sim/joint_model.py (docs/joints.md); this elastic picture is kept as it was.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from smalab.sim import constitutive, geometry
from smalab.sim.params import WireParams


def joint_curvature(
    T_a_C: ArrayLike, T_b_C: ArrayLike, wire_a: WireParams, wire_b: WireParams
) -> NDArray[np.float64]:
    """The joint's curvature (1/cm), positive toward wire a's arc."""
    xi_a = constitutive.martensite_fraction(T_a_C, 0.0, wire_a)
    xi_b = constitutive.martensite_fraction(T_b_C, 0.0, wire_b)
    k_a = geometry.curvature_from_strain(wire_a.eps_L * xi_a, wire_a)
    k_b = -geometry.curvature_from_strain(wire_b.eps_L * xi_b, wire_b)
    E_a = constitutive.modulus(xi_a, wire_a)
    E_b = constitutive.modulus(xi_b, wire_b)
    return np.asarray((E_a * k_a + E_b * k_b) / (E_a + E_b))
