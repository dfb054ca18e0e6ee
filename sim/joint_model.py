"""The antagonistic joint with one-way, hysteretic wires: geometry and moment balance.

Two arc-annealed wires of length l span a 1-DOF joint on opposite sides. Each
is clamped tangentially at both ends, so it takes the joint's bending: its
own curvature (toward its own arc) is kappa = (phi_0 +- phi) / l, phi the
joint angle (rad, positive toward wire a). **choice** (docs/joints.md): the
clamps are angled by phi_0 = mount * l / r0 so that at phi = 0 each wire is
part-way between its arc and straight (mount 0.5: half-way). Then over the
joint's range, +-43.9° with the paper's wire, neither wire is bent past its
arc or past straight, the only range Table 1's model describes (eps_L = 0.0195
is the straight wire). By Eq. 1 the strains still to recover are

    eps_a = (d/2)(1/r0) - g (phi_0 + phi),  eps_b = (d/2)(1/r0) - g (phi_0 - phi),  g = d/(2 l)

Each wire's outer-fibre stress gives it a bending moment S sigma (S = pi d^3/32,
the elastic section modulus; the paper's stresses are outer-fibre). A wire
strained beyond its free shape (sigma > 0) pushes the joint toward its own
arc, so the balance with an external moment M (N mm, positive toward a) is

    S sigma_a - S sigma_b + M = 0

with each sigma from the hysteretic wire (sim/hysteresis.py: E(xi) of Eq. 4,
the austenite 2.1x stiffer than martensite with Table 1's moduli). Eliminating
phi, (eps_a(sigma_a) - eps_a0)/g_a + (eps_b(sigma_a + M/S) - eps_b0)/g_b = 0
rises with sigma_a: one root, found by Brent's method (scipy.optimize.brentq).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from scipy.optimize import brentq

from smalab.sim import hysteresis
from smalab.sim.hysteresis import WireState
from smalab.sim.params import WireParams

SIGMA_BRACKET_MPa = 3000.0  # the root is searched within +-3 GPa


@dataclass(frozen=True)
class JointParams:
    """One joint: its two wires (a pulls the angle up, b down) and how they are mounted."""

    wire_a: WireParams = field(default_factory=WireParams)
    wire_b: WireParams = field(default_factory=WireParams)
    mount: float = 0.5  # each wire's neutral strain, as a share of its straightening strain d/(2 r0)

    def __post_init__(self) -> None:
        if not 0.0 < self.mount < 1.0:
            raise ValueError(f"joint mount must be in (0, 1), got {self.mount}")

    @property
    def section_mm3(self) -> tuple[float, float]:
        """S = pi d^3 / 32 of each wire, mm^3."""
        a, b = (math.pi * (10.0 * w.d_cm) ** 3 / 32.0 for w in (self.wire_a, self.wire_b))
        return a, b

    def strain_per_rad(self, wire: WireParams) -> float:
        """g = d / (2 l): the outer fibre's strain per radian of joint angle."""
        return wire.d_cm / (2.0 * wire.length_cm)

    def neutral_strain(self, wire: WireParams) -> float:
        """The wire's strain at phi = 0 (mount x the straightening strain d/(2 r0))."""
        return self.mount * wire.d_cm / (2.0 * wire.r0_cm)

    def strains(self, phi_rad: float) -> tuple[float, float]:
        """(eps_a, eps_b) at joint angle phi (Eq. 1 with the mount)."""
        a, b = self.wire_a, self.wire_b
        return (
            self.neutral_strain(a) - self.strain_per_rad(a) * phi_rad,
            self.neutral_strain(b) + self.strain_per_rad(b) * phi_rad,
        )

    @property
    def range_rad(self) -> tuple[float, float]:
        """Angles over which both wires stay between their arc and straight."""
        a, b = self.wire_a, self.wire_b
        ga, gb = self.strain_per_rad(a), self.strain_per_rad(b)
        sa, sb = a.d_cm / (2.0 * a.r0_cm), b.d_cm / (2.0 * b.r0_cm)
        hi = min(self.neutral_strain(a) / ga, (sb - self.neutral_strain(b)) / gb)
        lo = max(-(sa - self.neutral_strain(a)) / ga, -self.neutral_strain(b) / gb)
        return lo, hi

    @property
    def range_deg(self) -> tuple[float, float]:
        lo, hi = self.range_rad
        return math.degrees(lo), math.degrees(hi)


@dataclass(frozen=True)
class JointState:
    """The joint after a quasi-static step: both wires' histories and the balance found."""

    wire_a: WireState
    wire_b: WireState
    angle_rad: float = 0.0
    sigma_a_MPa: float = 0.0
    sigma_b_MPa: float = 0.0

    @property
    def angle_deg(self) -> float:
        return math.degrees(self.angle_rad)


def assembled(p: JointParams) -> JointState:
    """Both wires cold and stress-free at the neutral angle (as mounted)."""
    return JointState(
        wire_a=hysteresis.assembled(p.neutral_strain(p.wire_a), p.wire_a),
        wire_b=hysteresis.assembled(p.neutral_strain(p.wire_b), p.wire_b),
    )


def equilibrium(
    state: JointState, T_a_C: float, T_b_C: float, p: JointParams, moment_Nmm: float = 0.0
) -> JointState:
    """The joint's new balance with the wires at (T_a, T_b) and an external moment (N mm)."""
    a, b = p.wire_a, p.wire_b
    S_a, S_b = p.section_mm3
    ga, gb = p.strain_per_rad(a), p.strain_per_rad(b)
    ea0, eb0 = p.neutral_strain(a), p.neutral_strain(b)

    def sigma_b(sigma_a: float) -> float:
        return (S_a * sigma_a + moment_Nmm) / S_b

    def residual(sigma_a: float) -> float:
        eps_a, _ = hysteresis.strain_at(state.wire_a, T_a_C, sigma_a, a)
        eps_b, _ = hysteresis.strain_at(state.wire_b, T_b_C, sigma_b(sigma_a), b)
        return (eps_a - ea0) / ga + (eps_b - eb0) / gb

    lo, hi = -SIGMA_BRACKET_MPa, SIGMA_BRACKET_MPa
    if not residual(lo) < 0.0 < residual(hi):
        raise ValueError(f"no balance within +-{SIGMA_BRACKET_MPa:.0f} MPa (moment {moment_Nmm} N mm)")
    s_a = float(brentq(residual, lo, hi, xtol=1e-9, rtol=1e-12, maxiter=200))
    s_b = sigma_b(s_a)
    eps_a, new_a = hysteresis.strain_at(state.wire_a, T_a_C, s_a, a)
    _, new_b = hysteresis.strain_at(state.wire_b, T_b_C, s_b, b)
    return JointState(
        wire_a=new_a, wire_b=new_b, angle_rad=(ea0 - eps_a) / ga, sigma_a_MPa=s_a, sigma_b_MPa=s_b
    )
