"""The hysteretic wire (sim/hysteresis.py) per tick, compiled: the single-wire rig's and the batch's.

`sim.hysteresis.respond` is the law, scalar and in Python; this is the same law
in the same order of operations, compiled (numba) so that the simulated rig can
carry each wire's transformation history tick by tick (500 Hz x 300 s x W
calls). `sim.rig.advance` runs `wire_ticks` over a block; the batch simulator
(`backend.batch_wire`) calls `tick` inside its own compiled loop: one
implementation for both, so a batch of one still equals the headless run.
tests/unit/test_hysteresis_jit.py compares `respond` here with the scalar one
over random (T, sigma) paths, both laws.

Two shortcuts, exact (they skip only evaluations whose outcome is known):
`heat_mark`, the highest temperature at which the heating law was evaluated
since the state last changed other than by heating at the same stress (the
heating fraction only falls with T, so at or below it heating cannot
transform), and `cool_mark`, the same for cooling (at or above it, or above
M_s, cooling cannot transform). Pass -inf / +inf for none.

Wire parameters travel as a flat float vector (`wire_vector`, the `WIRE_*`
slots), the load as `load_vector` (`LOAD_*`). Units: °C, MPa, strain 1. Pure.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smalab.sim.kernel_jit import kernel_jit
from smalab.sim.params import LoadParams, WireParams

Array = NDArray[np.float64]

LN_100 = math.log(100.0)
_EPS = 1e-15  # sim.hysteresis._EPS

# Wire slots (sim.params.WireParams).
WIRE_LAW = 0  # 0 tanaka (Eq. 7), 1 liang_rogers (Eq. 6)
WIRE_E_A = 1
WIRE_E_M = 2
WIRE_C_A = 3
WIRE_A_S = 4
WIRE_A_F = 5
WIRE_EPS_L = 6
WIRE_SIGMA0 = 7
WIRE_D = 8
WIRE_R0 = 9
WIRE_M_S = 10
WIRE_M_F = 11
WIRE_C_M = 12
WIRE_SIGMA_S_CR = 13
WIRE_SIGMA_F_CR = 14
WIRE_SLOTS = 15

LOAD_SPRING = 0  # 1.0 for a spring, 0.0 for a constant load
LOAD_SIGMA = 1
LOAD_STIFFNESS = 2
LOAD_SLOTS = 3

SPRING_ITERATIONS = 12  # sim.rig.check_load keeps them a contraction

# The state's columns (sim.hysteresis.WireState).
XI, XI_S, XI_A0, XI_M0 = 0, 1, 2, 3
STATE_SLOTS = 4


def wire_vector(wire: WireParams) -> Array:
    return np.array(
        [
            0.0 if wire.law == "tanaka" else 1.0,
            wire.E_A_MPa,
            wire.E_M_MPa,
            wire.C_A_MPa_per_C,
            wire.A_s_C,
            wire.A_f_C,
            wire.eps_L,
            wire.sigma0_MPa,
            wire.d_cm,
            wire.r0_cm,
            wire.M_s_C,
            wire.M_f_C,
            wire.C_M_MPa_per_C,
            wire.sigma_s_cr_MPa,
            wire.sigma_f_cr_MPa,
        ]
    )


def load_vector(load: LoadParams) -> Array:
    return np.array([1.0 if load.kind == "spring" else 0.0, load.sigma_MPa, load.stiffness_MPa])


def _jit(fn: Any) -> Any:
    return kernel_jit(fn)


@_jit
def heating_fraction(T: float, sigma: float, w: Array) -> float:
    """hysteresis.heating_fraction: xi on heating from full martensite (Eq. 7 or Eq. 6)."""
    if w[WIRE_LAW] == 0.0:
        a_A = LN_100 / (w[WIRE_A_F] - w[WIRE_A_S])
        return float(np.exp(min(a_A * (w[WIRE_A_S] - T) + a_A / w[WIRE_C_A] * sigma, 0.0)))
    a_A = np.pi / (w[WIRE_A_F] - w[WIRE_A_S])
    phase = min(max(a_A * (T - w[WIRE_A_S]) - a_A / w[WIRE_C_A] * sigma, 0.0), np.pi)
    return float(0.5 * (np.cos(phase) + 1.0))


@_jit
def cooling_fraction(T: float, w: Array) -> float:
    """hysteresis.cooling_fraction: g_M, twinned martensite formed on cooling from austenite."""
    M_s, M_f = w[WIRE_M_S], w[WIRE_M_F]
    if T >= M_s:
        return 0.0
    if w[WIRE_LAW] == 0.0:
        a_M = LN_100 / (M_s - M_f)
        return float(1.0 - np.exp(a_M * (T - M_s)))
    if T <= M_f:
        return 1.0
    return float(0.5 * (np.cos(np.pi * (T - M_f) / (M_s - M_f)) + 1.0))


@_jit
def detwinned_floor(sigma: float, T: float, w: Array) -> float:
    """hysteresis.detwinned_floor: S(sigma, T), Brinson's detwinned fraction (0 below the band)."""
    shift = w[WIRE_C_M] * max(T - w[WIRE_M_S], 0.0)
    start = w[WIRE_SIGMA_S_CR] + shift
    if abs(sigma) <= start:
        return 0.0  # u = 0: no cosine needed
    finish = w[WIRE_SIGMA_F_CR] + shift
    u = min(max((abs(sigma) - start) / (finish - start), 0.0), 1.0)
    return float(0.5 * (1.0 - np.cos(np.pi * u)))


@_jit
def respond(
    xi: float,
    xi_S: float,
    xi_A0: float,
    xi_M0: float,
    T: float,
    sigma: float,
    w: Array,
    heat_mark: float,
    cool_mark: float,
) -> tuple[float, float, float, float, float, float]:
    """hysteresis.respond: the state after (T, sigma), and the new marks (see the module's doc).

    Returns (xi, xi_S, xi_A0, xi_M0, heat_mark, cool_mark)."""
    heated_now = False
    if T > heat_mark:
        heated = xi_A0 * heating_fraction(T, sigma, w)
        if heated < xi - _EPS:
            xi_S = xi_S * heated / xi if xi > 0.0 else 0.0
            xi = heated
            xi_M0 = xi
            heated_now = True
            cool_mark = math.inf  # the cooling branch's anchor moved
        heat_mark = T
    if not heated_now and T < cool_mark and T < w[WIRE_M_S]:
        cooled = xi_M0 + (1.0 - xi_M0) * cooling_fraction(T, w)
        if cooled > xi + _EPS:
            xi = cooled  # new martensite is twinned: xi_S unchanged
            xi_A0 = xi
            heat_mark = -math.inf  # the heating branch's anchor moved
        cool_mark = T
    # Detwinning (tension) or twinning back (compression, bent past the arc).
    floor = detwinned_floor(sigma, T, w)
    if sigma > 0.0 and floor > xi_S:
        free = 1.0 - xi_S
        from_austenite = (floor - xi_S) * (1.0 - xi) / free if free > 0.0 else 0.0
        xi = min(xi + from_austenite, 1.0)
        xi_S = floor
        xi_A0 = max(xi_A0, xi)
        heat_mark = -math.inf
        cool_mark = math.inf
    elif sigma < 0.0 and xi_S > xi * (1.0 - floor):
        xi_S = xi * (1.0 - floor)
        heat_mark = -math.inf
        cool_mark = math.inf
    return xi, min(xi_S, xi), xi_A0, min(xi_M0, xi), heat_mark, cool_mark


@_jit
def strain(xi: float, xi_S: float, sigma: float, w: Array) -> float:
    """hysteresis.strain: Eq. 3 (Theta = 0) with Brinson's split, eps_L xi_S + (sigma - sigma0)/E(xi)."""
    E = w[WIRE_E_A] + xi * (w[WIRE_E_M] - w[WIRE_E_A])  # Eq. 4
    return float(w[WIRE_EPS_L] * xi_S + (sigma - w[WIRE_SIGMA0]) / E)


@_jit
def tick(
    xi: float,
    xi_S: float,
    xi_A0: float,
    xi_M0: float,
    T: float,
    load: Array,
    w: Array,
    heat_mark: float,
    cool_mark: float,
) -> tuple[float, float, float, float, float, float, float]:
    """One tick of the wire at temperature T under the rig's load: its strain and its new state.

    A constant load: respond at sigma. A spring: its equilibrium with the hysteretic wire,
    eps = strain(respond(state, T, sigma(eps))), sigma(eps) = sigma_pre + k (eps_L - eps), by
    SPRING_ITERATIONS contractions from the tick's state (sim.rig.check_load), as
    sim.rig.equilibrium_strain iterates the heating law. Returns (eps, xi, xi_S, xi_A0, xi_M0,
    heat_mark, cool_mark)."""
    sigma = load[LOAD_SIGMA]
    if load[LOAD_SPRING] == 0.0:
        a, s, a0, m0, hm, cm = respond(xi, xi_S, xi_A0, xi_M0, T, sigma, w, heat_mark, cool_mark)
        return strain(a, s, sigma, w), a, s, a0, m0, hm, cm
    # The stress changes with every iteration: no marks.
    a, s, a0, m0, _, _ = respond(xi, xi_S, xi_A0, xi_M0, T, sigma, w, -math.inf, math.inf)
    eps = strain(a, s, sigma, w)
    for _ in range(SPRING_ITERATIONS):
        sigma = load[LOAD_SIGMA] + load[LOAD_STIFFNESS] * (w[WIRE_EPS_L] - eps)
        a, s, a0, m0, _, _ = respond(xi, xi_S, xi_A0, xi_M0, T, sigma, w, -math.inf, math.inf)
        eps = strain(a, s, sigma, w)
    return eps, a, s, a0, m0, -math.inf, math.inf


@_jit
def wire_ticks(T: Array, state: Array, load: Array, w: Array) -> Array:
    """The true strain per tick and wire for temperatures T (n, W), from `state` (W, 4: xi, xi_S,
    xi_A0, xi_M0), which is updated in place to the state after the last tick."""
    n, W = T.shape
    out = np.empty((n, W))
    for j in range(W):
        xi, xi_S, xi_A0, xi_M0 = state[j, XI], state[j, XI_S], state[j, XI_A0], state[j, XI_M0]
        hm, cm = -math.inf, math.inf
        for k in range(n):
            eps, xi, xi_S, xi_A0, xi_M0, hm, cm = tick(xi, xi_S, xi_A0, xi_M0, T[k, j], load, w, hm, cm)
            out[k, j] = eps
        state[j, XI], state[j, XI_S], state[j, XI_A0], state[j, XI_M0] = xi, xi_S, xi_A0, xi_M0
    return out
