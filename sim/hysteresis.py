"""The one-way wire with hysteresis: its transformation history as a small frozen state.

Brinson (1993) splits the martensite fraction xi into a detwinned
(stress-induced) part xi_S, which carries the strain, and a twinned
(temperature-induced) part xi_T = xi - xi_S, which keeps the wire's shape.
In this package's convention (strain still to recover, relative to the
annealed arc; sim/constitutive.py) Eq. 3 with Theta = 0 reads

    eps = eps_L xi_S + (sigma - sigma0) / E(xi)                      (Eqs. 3, 4)

and a wire straightened cold (xi = xi_S = 1) heated under a stress follows
exactly the paper's Eq. 6/7 (`constitutive.strain`). The laws, each a pure
function of (state, T, sigma):

- heating (M -> A), the paper's law, scaled from where this heating began
  (Brinson's xi_0): xi = xi_A0 f_A(T, sigma), f_A = Eq. 7 (Tanaka) or Eq. 6
  (Liang-Rogers); xi_S and xi_T fall in proportion (Brinson's Eq. for
  conversion to austenite);
- cooling (A -> twinned M) between M_s and M_f, the same family as the
  heating law: xi = xi_M0 + (1 - xi_M0) g_M(T), with g_M = 1 - exp(a_M (T - M_s)),
  a_M = ln(100)/(M_s - M_f) (Tanaka), or (1/2){cos[pi (T - M_f)/(M_s - M_f)] + 1}
  (Liang-Rogers); the new martensite is twinned: no strain;
- detwinning (Brinson 1993): the detwinned fraction is at least
  S = (1/2)(1 - cos(pi u)), u = (sigma - sigma_s^cr - C_M max(T - M_s, 0)) /
  (sigma_f^cr - sigma_s^cr) in [0, 1], taken from austenite and twinned
  martensite in proportion (above M_s: stress-induced martensite); a
  compressive stress (the wire bent past its arc) twins it back the same way.

Inner loops: each branch only moves xi one way (heating only lowers it,
cooling only raises it) and each anchor (xi_A0, xi_M0) is reset only when
the other branch actually transformed, so a partial cycle returns to where
it turned and stays inside the outer loop (tests/unit/test_hysteresis.py).
Units: °C, MPa, strain 1. Scalar and pure (math, no numpy: the joint's
equilibrium calls these thousands of times per second).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from smalab.sim.params import WireParams

LN_100 = math.log(100.0)
_EPS = 1e-15


@dataclass(frozen=True)
class WireState:
    """The wire's transformation history (all fractions in [0, 1])."""

    xi: float = 1.0  # martensite fraction
    xi_S: float = 1.0  # of which detwinned (carries strain eps_L xi_S)
    xi_A0: float = 1.0  # martensite where the current heating branch began
    xi_M0: float = 1.0  # martensite where the current cooling branch began

    @property
    def xi_T(self) -> float:
        return self.xi - self.xi_S


STRAIGHT = WireState()  # straightened cold: all detwinned martensite (eps = eps_L)


def assembled(strain: float, wire: WireParams) -> WireState:
    """Cold martensite forced to `strain` and left stress-free (detwinned share eps/eps_L)."""
    share = min(max(strain / wire.eps_L, 0.0), 1.0)
    return WireState(xi=1.0, xi_S=share, xi_A0=1.0, xi_M0=1.0)


def heating_fraction(T_C: float, sigma_MPa: float, wire: WireParams) -> float:
    """The paper's law: xi on heating from full martensite (Eq. 7 or Eq. 6)."""
    if wire.law == "tanaka":
        a_A = LN_100 / (wire.A_f_C - wire.A_s_C)
        return math.exp(min(a_A * (wire.A_s_C - T_C) + a_A / wire.C_A_MPa_per_C * sigma_MPa, 0.0))
    a_A = math.pi / (wire.A_f_C - wire.A_s_C)
    phase = min(max(a_A * (T_C - wire.A_s_C) - a_A / wire.C_A_MPa_per_C * sigma_MPa, 0.0), math.pi)
    return 0.5 * (math.cos(phase) + 1.0)


def cooling_fraction(T_C: float, wire: WireParams) -> float:
    """g_M: twinned martensite formed on cooling from full austenite (0 above M_s, ~1 at M_f)."""
    if T_C >= wire.M_s_C:
        return 0.0
    if wire.law == "tanaka":
        a_M = LN_100 / (wire.M_s_C - wire.M_f_C)
        return 1.0 - math.exp(a_M * (T_C - wire.M_s_C))
    if T_C <= wire.M_f_C:
        return 1.0
    return 0.5 * (math.cos(math.pi * (T_C - wire.M_f_C) / (wire.M_s_C - wire.M_f_C)) + 1.0)


def critical_stress_MPa(T_C: float, wire: WireParams) -> tuple[float, float]:
    """Brinson's detwinning band at T: (start, finish), raised by C_M above M_s."""
    shift = wire.C_M_MPa_per_C * max(T_C - wire.M_s_C, 0.0)
    return wire.sigma_s_cr_MPa + shift, wire.sigma_f_cr_MPa + shift


def detwinned_floor(sigma_MPa: float, T_C: float, wire: WireParams) -> float:
    """S(sigma, T): the detwinned fraction a stress of |sigma| at T forces (Brinson 1993)."""
    start, finish = critical_stress_MPa(T_C, wire)
    u = min(max((abs(sigma_MPa) - start) / (finish - start), 0.0), 1.0)
    return 0.5 * (1.0 - math.cos(math.pi * u))


def modulus(xi: float, wire: WireParams) -> float:
    """Eq. 4: E(xi) = E_A + xi (E_M - E_A), MPa."""
    return wire.E_A_MPa + xi * (wire.E_M_MPa - wire.E_A_MPa)


def respond(state: WireState, T_C: float, sigma_MPa: float, wire: WireParams) -> WireState:
    """The wire's state after it is brought to (T, sigma) from `state` (quasi-static)."""
    xi, xi_S, xi_A0, xi_M0 = state.xi, state.xi_S, state.xi_A0, state.xi_M0
    # Heating branch (the paper's law), scaled from where it began.
    heated = xi_A0 * heating_fraction(T_C, sigma_MPa, wire)
    if heated < xi - _EPS:
        xi_S = xi_S * heated / xi if xi > 0.0 else 0.0
        xi = heated
        xi_M0 = xi
    else:
        cooled = xi_M0 + (1.0 - xi_M0) * cooling_fraction(T_C, wire)
        if cooled > xi + _EPS:
            xi = cooled  # new martensite is twinned: xi_S unchanged
            xi_A0 = xi
    # Detwinning (tension) or twinning back (compression, bent past the arc).
    floor = detwinned_floor(sigma_MPa, T_C, wire)
    if sigma_MPa > 0.0 and floor > xi_S:
        # Brinson: the new detwinned martensite comes from austenite and twinned
        # martensite in proportion to what there is of each.
        free = 1.0 - xi_S
        from_austenite = (floor - xi_S) * (1.0 - xi) / free if free > 0.0 else 0.0
        xi = min(xi + from_austenite, 1.0)
        xi_S = floor
        xi_A0 = max(xi_A0, xi)
    elif sigma_MPa < 0.0 and xi_S > xi * (1.0 - floor):
        xi_S = xi * (1.0 - floor)
    return WireState(xi=xi, xi_S=min(xi_S, xi), xi_A0=xi_A0, xi_M0=min(xi_M0, xi))


def strain(state: WireState, sigma_MPa: float, wire: WireParams) -> float:
    """Eq. 3 (Theta = 0) with Brinson's split: eps = eps_L xi_S + (sigma - sigma0)/E(xi)."""
    return wire.eps_L * state.xi_S + (sigma_MPa - wire.sigma0_MPa) / modulus(state.xi, wire)


def strain_at(state: WireState, T_C: float, sigma_MPa: float, wire: WireParams) -> tuple[float, WireState]:
    """respond then strain: what the wire shows at (T, sigma), and its new state."""
    new = respond(state, T_C, sigma_MPa, wire)
    return strain(new, sigma_MPa, wire), new


def loop_midpoints_C(wire: WireParams, sigma_MPa: float = 0.0) -> tuple[float, float]:
    """Where xi = 1/2 on the outer heating branch (at sigma) and the outer cooling branch (no load).

    Their difference is the loop's width at mid-transformation (docs/joints.md).
    """
    if wire.law == "tanaka":
        heat = (
            wire.A_s_C + sigma_MPa / wire.C_A_MPa_per_C + math.log(2.0) * (wire.A_f_C - wire.A_s_C) / LN_100
        )
        cool = wire.M_s_C - math.log(2.0) * (wire.M_s_C - wire.M_f_C) / LN_100
    else:
        heat = 0.5 * (wire.A_s_C + wire.A_f_C) + sigma_MPa / wire.C_A_MPa_per_C
        cool = 0.5 * (wire.M_s_C + wire.M_f_C)
    return heat, cool
