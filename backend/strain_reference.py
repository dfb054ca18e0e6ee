"""Strain -> temperature reference along the wire's branch (issue 11 §1; sim/hysteresis.py).

The one-way wire's strain is not a function of temperature alone: it depends
on where the wire has been. So the asked strain eps_i is converted sample by
sample, walking the wire's state (`hysteresis.respond`) from `STRAIGHT`, as
the plant starts, under the rig's load as `one_way.py` takes it (constant, or
a spring's sigma + k (eps_L - eps) at the strain asked for):

- a falling strain is the heating branch: the paper's law (Eq. 7, or Eq. 6)
  scaled from where this heating began, xi = xi_A0 f_A(T, sigma), with
  eps = eps_L xi_S + (sigma - sigma0)/E(xi) (Eqs. 3, 4; Brinson's split);
- a rising strain is the detwinning band (Brinson 1993): the temperature at
  which the load's floor S(sigma, T) = (1/2)(1 - cos(pi u)),
  u = (sigma - sigma_s^cr - C_M max(T - M_s, 0)) / (sigma_f^cr - sigma_s^cr),
  gives the asked strain. Above M_s, S falls as T rises (C_M = 8 MPa/°C), so a
  rise is a fall in temperature. Below M_s, S(sigma, T) = S(sigma, M_s) does not
  depend on T: what cooling further still adds is only the elastic give of the
  twinned martensite forming (E(xi) falls, Eq. 4); a rise beyond that is not
  reachable and `one_way.py` refuses it in words;
- a hold keeps the temperature, except before a rise: the strain is flat in T
  between the band and the heating branch, so there the reference cools (as
  fast as passive cooling allows) down to where the load starts detwinning.

Both branches are one scalar root in T of the same monotone function, the
strain `respond` gives from the current state at T (non-increasing in T), so
the reference is right by construction; `walk` runs `respond` along it
once more and a sample off by more than CHECK_TOLERANCE is refused.
Units: °C, MPa, s, strain 1. Pure: no clocks, no I/O.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from smalab.backend import one_way
from smalab.sim import constitutive, hysteresis
from smalab.sim.hysteresis import STRAIGHT, WireState
from smalab.sim.params import WireParams

Array = NDArray[np.float64]

QUASI_STATIC_STRAIN_RATE = 0.0005  # 1/s (Prahlad & Chopra, section 3.2)
HOLD_TOLERANCE = 1e-6  # strain: a sample within this of the wire's strain is a hold
CHECK_TOLERANCE = 2e-6  # strain: the walked wire must show the asked strain to this
BAND_EDGE = 1e-7  # strain: where the band "starts" (the strain risen by this)
_WIDTH_C = 1e-9  # bisection in T down to this, °C
_BRACKET_C = 0.5  # first half-width of the bracket around the last sample's T, °C
_COOL_MARGIN_C = 1e-3  # stay this far above the passive-cooling floor (trajectories checks at 1e-6)


class StrainReferenceError(ValueError):
    """A strain the wire cannot be brought to here; the message names the time and why."""


def reference_for_trajectory(
    t: Array,
    eps: Array,
    wire: WireParams,
    *,
    sigma_MPa: float,
    stiffness_MPa: float,
    antagonist: bool,
    cold_C: float,
    a2_per_s: float,
    allow_fast: bool,
) -> Array:
    """A strain trajectory's checks (range, quasi-static rate, one_way.py) and its reference, °C.

    antagonist: every wire is in a joint, its antagonist straightens it: the
    heating law (Eq. 7 under the load, constitutive.temperature_for_strain).
    """
    for i in range(len(eps)):
        if not 0.0 <= eps[i] <= wire.eps_L:
            raise StrainReferenceError(
                f"strain {eps[i]:g} at t = {t[i]:g} s is outside what the wire can recover "
                f"[0, {wire.eps_L:g}]"
            )
    if not allow_fast and len(eps) > 1:
        rate = np.abs(np.diff(eps)) / np.diff(t)
        over = rate > QUASI_STATIC_STRAIN_RATE * (1 + 1e-9)
        if over.any():
            i = int(np.argmax(over))
            raise StrainReferenceError(
                f"strain rate {rate[i]:.3g} 1/s at t = {t[i]:g} s is above the quasi-static limit "
                f"{QUASI_STATIC_STRAIN_RATE:g} 1/s; set allow_fast to run it anyway"
            )
    if not antagonist:
        why = one_way.refusal(t, eps, wire, sigma_MPa=sigma_MPa, stiffness_MPa=stiffness_MPa, cold_C=cold_C)
        if why is not None:
            raise StrainReferenceError(why)
    if antagonist:
        T = constitutive.temperature_for_strain(eps, sigma_MPa, wire)
        unreachable = ~np.isfinite(T)
        if unreachable.any():
            i = int(np.argmax(unreachable))
            raise StrainReferenceError(
                f"strain {eps[i]:g} at t = {t[i]:g} s needs a fully austenitic wire, "
                "which the model reaches at no finite temperature"
            )
        return T
    return temperature_reference(
        t, eps, wire, sigma_MPa=sigma_MPa, stiffness_MPa=stiffness_MPa, cold_C=cold_C, a2_per_s=a2_per_s
    )


def _highest_T_at_least(
    state: WireState, target: float, sigma: float, wire: WireParams, lo: float, hi: float, near: float
) -> float:
    """The highest T in [lo, hi] where the wire brought from `state` shows >= target
    (the strain at lo must be >= target).

    The shown strain is non-increasing in T (heating lowers it, a cooler wire
    detwins more), so this is the root where it is strict and the top of a
    flat stretch (the start of the transformation, as constitutive's inverse).
    The bracket grows from `near` (the last sample's T: the root is usually close).
    """

    def at_least(T: float) -> bool:
        return hysteresis.strain_at(state, T, sigma, wire)[0] >= target

    step = _BRACKET_C
    while step < hi - lo:
        a, b = max(lo, near - step), min(hi, near + step)
        if (a == lo or at_least(a)) and (b == hi or not at_least(b)):
            lo, hi = a, b
            break
        step *= 4.0
    while hi - lo > _WIDTH_C:
        mid = 0.5 * (lo + hi)
        if at_least(mid):
            lo = mid
        else:
            hi = mid
    return lo


def _rises_next(eps: Array, i: int, now: float) -> bool:
    """Is the first later sample that differs from `now` a rise?"""
    for e in eps[i + 1 :]:
        if abs(float(e) - now) > HOLD_TOLERANCE:
            return float(e) > now
    return False


def temperature_reference(
    t: Array,
    eps: Array,
    wire: WireParams,
    *,
    sigma_MPa: float,
    stiffness_MPa: float,
    cold_C: float,
    a2_per_s: float,
) -> Array:
    """The reference temperature (°C) of each sample of the strain trajectory (t s, eps 1).

    cold_C: the coldest the wire gets (the room); a2_per_s: passive cooling,
    T_amb + (T - T_amb) exp(-a2 dt). Raises StrainReferenceError where a sample
    needs a fully austenitic wire, a wire colder than the room, or faster
    cooling than passive at a reversal.
    """
    hi_C = wire.A_f_C + max(sigma_MPa, 0.0) / wire.C_A_MPa_per_C + 40.0 * (wire.A_f_C - wire.A_s_C)
    T = np.empty(len(eps))
    state = STRAIGHT
    for i in range(len(eps)):
        target = float(eps[i])
        sigma = one_way.load_stress_MPa(target, sigma_MPa, stiffness_MPa, wire)
        now = hysteresis.strain(state, sigma, wire) if i > 0 else math.inf
        if i > 0 and abs(target - now) <= HOLD_TOLERANCE:
            Ti = float(T[i - 1])
            if _rises_next(eps, i, now):
                edge = _highest_T_at_least(state, target + BAND_EDGE, sigma, wire, cold_C, Ti, Ti)
                floor = cold_C + (Ti - cold_C) * math.exp(-a2_per_s * float(t[i] - t[i - 1]))
                Ti = min(Ti, max(edge, floor + _COOL_MARGIN_C))
        else:
            if hysteresis.strain_at(state, cold_C, sigma, wire)[0] < target - CHECK_TOLERANCE:
                raise StrainReferenceError(
                    f"strain {target:.4g} at t = {float(t[i]):g} s is more than the rig's load "
                    f"({sigma:.4g} MPa) detwins the wire to even at {cold_C:g} °C (Brinson 1993)"
                )
            if hysteresis.strain_at(state, hi_C, sigma, wire)[0] >= target:
                raise StrainReferenceError(
                    f"strain {target:g} at t = {float(t[i]):g} s needs a fully austenitic wire, "
                    "which the model reaches at no finite temperature"
                )
            near = float(T[i - 1]) if i > 0 else wire.A_s_C
            Ti = _highest_T_at_least(state, target, sigma, wire, cold_C, hi_C, near)
            if i > 0 and target > now:
                _check_reversal(t, i, float(T[i - 1]), Ti, now, target, cold_C, a2_per_s)
        T[i] = Ti
        state = hysteresis.respond(state, Ti, sigma, wire)
    shown = walk(T, eps, wire, sigma_MPa=sigma_MPa, stiffness_MPa=stiffness_MPa)
    off = np.abs(shown - eps) > CHECK_TOLERANCE
    if off.any():
        i = int(np.argmax(off))
        raise StrainReferenceError(
            f"strain {float(eps[i]):.4g} at t = {float(t[i]):g} s: the wire brought along the reference "
            f"shows {shown[i]:.4g} there (the model's branch cannot give it)"
        )
    return T


def _check_reversal(
    t: Array, i: int, T_prev: float, Ti: float, now: float, target: float, cold_C: float, a2_per_s: float
) -> None:
    """Refuse a rise whose band temperature passive cooling cannot reach by t[i] (SPEC)."""
    dt = float(t[i] - t[i - 1])
    floor = cold_C + (T_prev - cold_C) * math.exp(-a2_per_s * dt)
    if Ti >= floor - 1e-6:
        return
    need_s = math.log((T_prev - cold_C) / (Ti - cold_C)) / a2_per_s
    raise StrainReferenceError(
        f"strain {target:.4g} at t = {float(t[i]):g} s rises again from {now:.4g}: the load detwins "
        f"the wire that far only at {Ti:.4g} °C, and passive cooling from {T_prev:.4g} °C reaches "
        f"at best {floor:.4g} °C in {dt:g} s; cooling that far takes about {need_s:.3g} s: "
        f"hold the strain at {now:.4g} that long before it rises (or let it rise more slowly)"
    )


def walk(
    T_C: Array, eps_or_load: Array, wire: WireParams, *, sigma_MPa: float, stiffness_MPa: float
) -> Array:
    """The strain the wire shows when brought along T_C from STRAIGHT, the load taken at the
    strain asked for (`eps_or_load`), as temperature_reference assumes."""
    state = STRAIGHT
    out = np.empty(len(T_C))
    for i in range(len(T_C)):
        sigma = one_way.load_stress_MPa(float(eps_or_load[i]), sigma_MPa, stiffness_MPa, wire)
        out[i], state = hysteresis.strain_at(state, float(T_C[i]), sigma, wire)
    return out
