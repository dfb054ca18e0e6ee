"""The constitutive model: Tanaka (Eqs. 3-5, 7) and the Liang-Rogers law (Eq. 6).

Units: temperature °C, stress MPa (outer-fibre), strain 1. The strain here is
the strain still to recover, relative to the annealed arc: eps_L for the
straight martensitic wire, 0 for the arc r0. Thermal expansion is neglected
(Theta = 0 in Eq. 3). The reference state of Eq. 3 is the straight martensitic
wire at sigma0: (sigma0, eps0, xi0) = (sigma0_MPa, eps_L, 1), so

    sigma - sigma0 = E(xi) (eps - eps_L) - eps_L E(xi) (xi - 1)
    =>  eps = eps_L xi(T, sigma) + (sigma - sigma0) / E(xi)

and at constant stress sigma0 this is eps - eps0 = eps_L (xi - xi0).
All functions accept numpy arrays and broadcast.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from smalab.sim.params import WireParams

Array = NDArray[np.float64]

LN_100 = math.log(100.0)


def tanaka_a_A(wire: WireParams) -> float:
    """a_A of Eq. 7 in 1/°C: xi = 0.01 at A_f under no stress."""
    return LN_100 / (wire.A_f_C - wire.A_s_C)


def martensite_fraction(T_C: ArrayLike, sigma_MPa: ArrayLike, wire: WireParams) -> Array:
    """xi on heating (M -> A), in [0, 1], from temperature and stress."""
    T = np.asarray(T_C, dtype=np.float64)
    sigma = np.asarray(sigma_MPa, dtype=np.float64)
    if wire.law == "tanaka":
        # Eq. 7: xi = exp(a_A (A_s - T) + b_A sigma), b_A = a_A / C_A, clipped to 1.
        a_A = tanaka_a_A(wire)
        b_A = a_A / wire.C_A_MPa_per_C
        expo = np.minimum(a_A * (wire.A_s_C - T) + b_A * sigma, 0.0)
        return np.exp(expo)
    # Eq. 6 with xi0 = 1: xi = (1/2){cos[a_A (T - A_s) + b_A sigma] + 1},
    # a_A = pi / (A_f - A_s), b_A = -a_A / C_A, held at 1 below and 0 above.
    a_A = math.pi / (wire.A_f_C - wire.A_s_C)
    b_A = -a_A / wire.C_A_MPa_per_C
    phase = np.clip(a_A * (T - wire.A_s_C) + b_A * sigma, 0.0, math.pi)
    return np.asarray(0.5 * (np.cos(phase) + 1.0), dtype=np.float64)


def modulus(xi: ArrayLike, wire: WireParams) -> Array:
    """Eq. 4: E(xi) = E_A + xi (E_M - E_A), MPa."""
    return np.asarray(wire.E_A_MPa + np.asarray(xi) * (wire.E_M_MPa - wire.E_A_MPa))


def transformation_tensor(xi: ArrayLike, wire: WireParams) -> Array:
    """Eq. 5: Omega(xi) = -eps_L E(xi), MPa."""
    return -wire.eps_L * modulus(xi, wire)


def strain(T_C: ArrayLike, sigma_MPa: ArrayLike, wire: WireParams) -> Array:
    """Forward model (Eq. 3 with Theta = 0): strain still to recover at (T, sigma)."""
    sigma = np.asarray(sigma_MPa, dtype=np.float64)
    xi = martensite_fraction(T_C, sigma, wire)
    return np.asarray(wire.eps_L * xi + (sigma - wire.sigma0_MPa) / modulus(xi, wire))


def _bisect(fun_decreasing: object, lo: Array, hi: Array, iterations: int) -> Array:
    """Vectorised bisection for the root of a function decreasing in its argument."""
    f = fun_decreasing
    assert callable(f)
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        positive = f(mid) > 0.0
        lo = np.where(positive, mid, lo)
        hi = np.where(positive, hi, mid)
    return np.asarray(0.5 * (lo + hi))


def temperature_for_strain(eps: ArrayLike, sigma_MPa: ArrayLike, wire: WireParams) -> Array:
    """Inverse model: the temperature (°C) that gives strain eps under sigma.

    Where xi = 1 (eps at or above the martensite value) the answer is the
    highest temperature that still gives it: the start of the transformation.
    Where eps is at or below the fully austenitic value the answer is +inf
    (the exponential law never quite reaches xi = 0); callers refuse it.
    """
    e = np.asarray(eps, dtype=np.float64)
    sigma = np.broadcast_to(np.asarray(sigma_MPa, dtype=np.float64), e.shape)
    if np.all(sigma == wire.sigma0_MPa):
        xi = e / wire.eps_L
        with np.errstate(divide="ignore", invalid="ignore"):
            if wire.law == "tanaka":
                a_A = tanaka_a_A(wire)
                b_A = a_A / wire.C_A_MPa_per_C
                T = wire.A_s_C + (b_A * sigma - np.log(np.clip(xi, 0.0, 1.0))) / a_A
            else:
                a_A = math.pi / (wire.A_f_C - wire.A_s_C)
                b_A = -a_A / wire.C_A_MPa_per_C
                T = wire.A_s_C + (np.arccos(np.clip(2.0 * xi - 1.0, -1.0, 1.0)) - b_A * sigma) / a_A
        return np.asarray(np.where(xi <= 0.0, np.inf, T), dtype=np.float64)
    # General case: the elastic term depends on xi too; strain decreases with T.
    start = wire.A_s_C + sigma / wire.C_A_MPa_per_C
    lo = np.array(start, dtype=np.float64)  # below this xi = 1: strain is flat in T
    hi = start + 40.0 * (wire.A_f_C - wire.A_s_C)
    eps_hi = strain(hi, sigma, wire)
    T = _bisect(lambda t: strain(t, sigma, wire) - e, lo.copy(), hi.copy(), 60)
    T = np.where(e >= strain(lo, sigma, wire), lo, T)
    return np.asarray(np.where(e <= eps_hi, np.inf, T), dtype=np.float64)


def stress_for_strain(eps: ArrayLike, T_C: ArrayLike, wire: WireParams) -> Array:
    """Force sensing: the stress (MPa) at which the wire at T_C shows strain eps.

    Solves Eq. 3 for sigma: strain(T, sigma) rises with sigma, so the root is
    unique. Searches +-5 GPa; outside that the answer is clipped there.
    """
    e = np.asarray(eps, dtype=np.float64)
    T = np.broadcast_to(np.asarray(T_C, dtype=np.float64), e.shape)
    lo = np.full(e.shape, -5000.0)
    hi = np.full(e.shape, 5000.0)
    # -(strain - eps) decreases with sigma.
    return _bisect(lambda s: e - strain(T, s, wire), lo, hi, 60)
