"""Can a one-way wire follow a strain trajectory? (issue 11 §1; sim/hysteresis.py, docs/joints.md)

Strain here is what is still to recover (0 at the annealed arc, eps_L straight).
Heating recovers it; cooling does not undo it: the austenite turns into twinned
martensite, which keeps the wire's shape. The strain rises again (the wire
straightens) only where a stress detwins the martensite (Brinson 1993): from
sigma_s^cr, fully at sigma_f^cr, raised by C_M above M_s. So after the wire has
recovered to its lowest strain m so far, the strain it can reach by cooling
under the rig's load sigma (constant, or a spring's at that strain) is at most

    max(m + sigma (1/E_M - 1/E_A),  eps_L S(sigma, T_cold) + sigma / E_M)

the first the elastic give of the softening wire (Eq. 4), the second what the
load detwins (S: hysteresis.detwinned_floor, at the coldest the wire gets, the
room, or M_s if the room is warmer). An antagonist wire in a joint is a bias
that straightens it: then anything in [0, eps_L] may be asked.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from smalab.sim.hysteresis import detwinned_floor
from smalab.sim.params import WireParams

Array = NDArray[np.float64]
TOLERANCE = 1e-9  # strain


def load_stress_MPa(eps: float, sigma_MPa: float, stiffness_MPa: float, wire: WireParams) -> float:
    """The load's stress at strain eps: constant, or a spring's (sim.params.LoadParams)."""
    return sigma_MPa + stiffness_MPa * (wire.eps_L - eps)


def highest_after_cooling(lowest: float, sigma_MPa: float, wire: WireParams, cold_C: float) -> float:
    """The strain a wire recovered to `lowest` can reach again by cooling under sigma (see above)."""
    s = max(sigma_MPa, 0.0)
    elastic = lowest + s * (1.0 / wire.E_M_MPa - 1.0 / wire.E_A_MPa)
    detwinned = wire.eps_L * detwinned_floor(s, min(cold_C, wire.M_s_C), wire) + s / wire.E_M_MPa
    return max(elastic, detwinned)


def first_unfollowable(
    t: Array,
    eps: Array,
    wire: WireParams,
    *,
    sigma_MPa: float,
    stiffness_MPa: float,
    cold_C: float,
) -> tuple[int, float, float, float] | None:
    """The first sample a one-way wire cannot reach, as (index, lowest so far, load MPa, highest
    reachable), or None if it can follow every one."""
    lowest = float(eps[0])
    for i in range(1, len(eps)):
        e = float(eps[i])
        if e > lowest + TOLERANCE:
            sigma = load_stress_MPa(e, sigma_MPa, stiffness_MPa, wire)
            top = highest_after_cooling(lowest, sigma, wire, cold_C)
            if e > top + TOLERANCE:
                return i, lowest, sigma, top
        lowest = min(lowest, e)
    return None


def refusal(
    t: Array, eps: Array, wire: WireParams, *, sigma_MPa: float, stiffness_MPa: float, cold_C: float
) -> str | None:
    """Why a one-way wire with this load cannot follow the strain trajectory, in words (or None)."""
    found = first_unfollowable(t, eps, wire, sigma_MPa=sigma_MPa, stiffness_MPa=stiffness_MPa, cold_C=cold_C)
    if found is None:
        return None
    i, lowest, sigma, top = found
    return (
        f"strain {eps[i]:.4g} at t = {t[i]:g} s rises again from {lowest:.4g}: a one-way wire keeps its "
        f"shape as it cools and straightens again only under a stress that detwins it "
        f"({wire.sigma_s_cr_MPa:g} to {wire.sigma_f_cr_MPa:g} MPa, Brinson 1993); the rig's load is "
        f"{sigma:.4g} MPa there, which lets it rise to {top:.4g} at most. Give the rig a bias: a load "
        "or a spring (the rig file's [sim.load]; smalab simulate --load/--spring), or pair the wire "
        "with an antagonist in a [[joint]]"
    )
