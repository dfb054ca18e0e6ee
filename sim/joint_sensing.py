"""Force sensing at a joint: the external moment from both temperatures and the measured angle.

The paper's stated use (section 1): with the strain (here the joint angle,
from the encoder or the image) and the temperature known, the constitutive
model gives the stress, so the force on the cannula in tissue. The angle
gives each wire's strain (Eq. 1 with the mount, sim/joint_model.py); each
wire's stress for that strain at its temperature comes from its hysteretic
model (Eq. 3 with Brinson's split), from the history the estimator has
followed; the balance S sigma_a - S sigma_b + M = 0 gives M.

The estimator is an observer: it carries the wires' transformation history
forward from what it measured, so it must see the run from its start.
Uncertainty: the RTD noise (sd per reading) and the encoder's quantum
(uniform: quantum / sqrt 12) propagated through the model by central
differences, added in quadrature (first order; the model's own error is not
in it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from scipy.optimize import brentq

from smalab.sim import hysteresis
from smalab.sim.hysteresis import WireState
from smalab.sim.joint_model import JointParams, JointState, SIGMA_BRACKET_MPa
from smalab.sim.params import WireParams


@dataclass(frozen=True)
class MomentEstimate:
    moment_Nmm: float  # external moment on the joint, positive toward wire a, N mm
    uncertainty_Nmm: float  # one standard deviation
    state: JointState  # the estimator's history after this reading


def wire_stress(state: WireState, T_C: float, eps: float, wire: WireParams) -> float:
    """The stress (MPa) at which the wire, from `state`, shows strain eps at T.

    One root: the strain rises with the stress."""

    def residual(sigma: float) -> float:
        return hysteresis.strain_at(state, T_C, sigma, wire)[0] - eps

    lo, hi = -SIGMA_BRACKET_MPa, SIGMA_BRACKET_MPa
    if residual(lo) >= 0.0:
        return lo
    if residual(hi) <= 0.0:
        return hi
    return float(brentq(residual, lo, hi, xtol=1e-9, rtol=1e-12, maxiter=200))


def _moment(
    state: JointState, T_a: float, T_b: float, angle_rad: float, p: JointParams
) -> tuple[float, float, float]:
    eps_a, eps_b = p.strains(angle_rad)
    s_a = wire_stress(state.wire_a, T_a, eps_a, p.wire_a)
    s_b = wire_stress(state.wire_b, T_b, eps_b, p.wire_b)
    S_a, S_b = p.section_mm3
    return S_b * s_b - S_a * s_a, s_a, s_b


def estimate_moment(
    state: JointState,
    T_a_C: float,
    T_b_C: float,
    angle_rad: float,
    p: JointParams,
    noise_C: float = 0.02,
    angle_quantum_rad: float = 2.0 * math.pi / 4096,
) -> MomentEstimate:
    """The external moment (N mm) and its standard uncertainty, and the estimator's next state."""
    M, s_a, s_b = _moment(state, T_a_C, T_b_C, angle_rad, p)
    u_angle = angle_quantum_rad / math.sqrt(12.0)
    parts = []
    for dTa, dTb, dphi, u in (
        (0.05, 0.0, 0.0, noise_C),
        (0.0, 0.05, 0.0, noise_C),
        (0.0, 0.0, 1e-4, u_angle),
    ):
        hi = _moment(state, T_a_C + dTa, T_b_C + dTb, angle_rad + dphi, p)[0]
        lo = _moment(state, T_a_C - dTa, T_b_C - dTb, angle_rad - dphi, p)[0]
        parts.append((hi - lo) / (2.0 * (dTa + dTb + dphi)) * u)
    new = JointState(
        wire_a=hysteresis.respond(state.wire_a, T_a_C, s_a, p.wire_a),
        wire_b=hysteresis.respond(state.wire_b, T_b_C, s_b, p.wire_b),
        angle_rad=angle_rad,
        sigma_a_MPa=s_a,
        sigma_b_MPa=s_b,
    )
    return MomentEstimate(moment_Nmm=M, uncertainty_Nmm=math.sqrt(sum(x * x for x in parts)), state=new)
