"""Where force sensing's inversion holds on the one-way wire, and the temperature's extra doubt there.

`force.sense_stress` solves Eq. 3 for sigma with xi = f_A(T, sigma) (Eq. 7 or Eq. 6) and
xi_S = xi: the strain of a wire straightened cold and heated under the stress
(sim/hysteresis.py). The one-way wire shows that strain only

- on a heating branch begun from all-detwinned martensite: the model wire's state has
  xi_A0 = 1 and xi_S = xi (STRAIGHT at a run's start; again after a cooling under a load
  that detwins all of it, sigma >= sigma_f^cr + C_M max(T - M_s, 0)). After a cooling
  without that (no load: the new martensite is twinned, eps stays ~0) the strain no
  longer says the stress: not sensed;
- at the hottest temperature since that branch began (heating only lowers xi; below the
  hottest the wire keeps the shape the hottest moment gave it, and the inversion at the
  lower temperature reads a stress the strain did not make: -650 MPa on the cooled wire).
  A period-mean reading within `hold_C` below its running maximum (a hold's noise and
  wobble, an overshoot's settling) is still sensed, inverted at the running maximum: the
  strain was made there, not at the reading.

The model wire is taken through the period-mean readings at the rig's load
(sim.hysteresis_jit.tick, as derived.ModelStrains takes it through the ticks). Where both
hold, the temperature that made the strain is not the period-mean reading, and the sd says
by how much: the RTD's lag (tau = rig.rtd.lag_s) puts the reading tau dT/dt below the wire
on a ramp (the rate between consecutive samples: an sd of tau |dT/dt|), and the wire's
hottest moment lies above the running maximum of the period means by the PWM ripple's peak
above a period's mean, up to r (`ripple_peak_C`, from Eq. 8's heating at the worst duty:
0.097 °C at P = 200 ms on the paper's rig), and about as much again from the true
temperature's period-to-period wobble, which the lagged reading smooths away. Measured
(examples/steps_paper.json, 140 MPa, paper and model controllers, seeds 0 and 1;
docs/physics.md): 0.13-0.155 °C on average, 80 % of periods within 0.04-0.19 °C. So the
inversion is at the running maximum + r, with an sd of r/sqrt(3) (uniform on [0, 2r]).
Pure; the carry makes any chunking give the whole's answer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from smalab.sim import hysteresis, hysteresis_jit, thermal
from smalab.sim.params import RigParams, WireParams

Array = NDArray[np.float64]

HOLD_C = 0.3  # °C below the running maximum still sensed (a hold's noise and wobble)
FRESH_TOL = 1e-6  # xi_A0 >= 1 - tol and xi_S >= xi - tol: the branch the inversion assumes


@dataclass(frozen=True)
class BranchCarry:
    """What one chunk leaves the next, per wire: the model wire's state (W, 4: xi, xi_S, xi_A0,
    xi_M0; None: its history unknown, nothing sensed), the running maximum of the temperature
    on the current fresh branch (°C, -inf for none) and the last sample (°C, NaN for none)."""

    state: Array | None
    mark_C: Array
    last_C: Array

    @classmethod
    def straight(cls, n_wires: int) -> BranchCarry:
        """A run's start: the wires straightened cold (hysteresis.STRAIGHT)."""
        s = hysteresis.STRAIGHT
        state = np.tile(np.array([s.xi, s.xi_S, s.xi_A0, s.xi_M0], dtype=np.float64), (n_wires, 1))
        return cls(state, np.full(n_wires, -math.inf), np.full(n_wires, np.nan))

    @classmethod
    def unknown(cls, n_wires: int) -> BranchCarry:
        """No run, or a run joined after its start: the history is not known."""
        return cls(None, np.full(n_wires, -math.inf), np.full(n_wires, np.nan))


def ripple_peak_C(rig: RigParams, period_s: float) -> float:
    """The PWM ripple's peak above a period's mean temperature (°C) at the worst duty d:
    max_d H(d) d (1 - d) P / 2, H = a1(d I^2) R I^2 the heating while on (Eqs. 8, 12;
    the cooling within a period neglected: an upper bound)."""
    d = np.linspace(0.0, 1.0, 201)
    I2 = rig.current_A**2
    H = thermal.a1(d * I2, rig.thermal) * rig.thermal.R_ohm * I2
    return float(np.max(H * d * (1.0 - d)) * period_s / 2.0)


def heating_branch(
    T_mean_C: NDArray[np.float64],
    spacing_s: float,
    period_s: float,
    carry: BranchCarry,
    rig: RigParams,
    wire: WireParams,
    hold_C: float = HOLD_C,
) -> tuple[NDArray[np.bool_], Array, Array, BranchCarry]:
    """(on the branch the inversion assumes, per sample (n, W); the temperature to invert at
    there, °C (the running maximum + r); its sd beyond the reading's noise, °C:
    sqrt((tau dT/dt)^2 + r^2/3); the carry after the last sample). T_mean_C: the means over
    a PWM period of period_s s of the readings (n, W), one every spacing_s s. NaN samples are
    not sensed and leave the state as it was."""
    T = np.asarray(T_mean_C, dtype=np.float64)
    n, W = T.shape
    on = np.zeros((n, W), dtype=np.bool_)
    T_at = np.full((n, W), np.nan)
    extra = np.full((n, W), np.nan)
    if carry.state is None:
        return on, T_at, extra, carry  # nothing known until the next run's start replaces the carry
    mark = carry.mark_C.copy()
    last = carry.last_C.copy()
    state = carry.state.copy()
    load = hysteresis_jit.load_vector(rig.load)
    w = hysteresis_jit.wire_vector(wire)
    lag_s = rig.rtd.lag_s
    r = ripple_peak_C(rig, period_s)
    for j in range(W):
        xi, xi_S, xi_A0, xi_M0 = (float(v) for v in state[j])
        m, prev = float(mark[j]), float(last[j])
        for k in range(n):
            t = float(T[k, j])
            if not math.isfinite(t):
                continue
            _, xi, xi_S, xi_A0, xi_M0, _, _ = hysteresis_jit.tick(
                xi, xi_S, xi_A0, xi_M0, t, load, w, -math.inf, math.inf
            )
            fresh = xi_A0 >= 1.0 - FRESH_TOL and xi_S >= xi - FRESH_TOL
            m = max(m, t) if fresh else -math.inf
            rate = (t - prev) / spacing_s if math.isfinite(prev) else 0.0
            prev = t
            if fresh and t >= m - hold_C:
                on[k, j] = True
                T_at[k, j] = m + r
                extra[k, j] = math.hypot(lag_s * rate, r / math.sqrt(3.0))
        state[j] = (xi, xi_S, xi_A0, xi_M0)
        mark[j], last[j] = m, prev
    return on, T_at, extra, BranchCarry(state, mark, last)


class HeatingBranch:
    """heating_branch over the live telemetry, carried from batch to batch: STRAIGHT where the
    rows' run_id changes to a run (its start), unknown where it changes to 0 (no run) and,
    unless `from_start`, before the first change seen (a run joined midway)."""

    def __init__(self, rig: RigParams, spacing_s: float, period_s: float, from_start: bool = False) -> None:
        self.rig = rig
        self.spacing_s = spacing_s
        self.period_s = period_s
        self._run_id: int | None = None
        W = rig.n_wires
        self._carry = BranchCarry.straight(W) if from_start else BranchCarry.unknown(W)
        self._from_start = from_start

    def __call__(
        self, T_mean_C: NDArray[np.float64], run_id: NDArray[np.int64], wire: WireParams
    ) -> tuple[NDArray[np.bool_], Array, Array]:
        """heating_branch's first three, the run_id's changes applied."""
        T = np.asarray(T_mean_C, dtype=np.float64)
        ids = np.asarray(run_id)
        on = np.zeros(T.shape, dtype=np.bool_)
        T_at = np.full(T.shape, np.nan)
        extra = np.full(T.shape, np.nan)
        if not len(T):
            return on, T_at, extra
        cuts = np.flatnonzero(ids[1:] != ids[:-1]) + 1
        for lo, hi in zip(np.r_[0, cuts], np.r_[cuts, len(T)], strict=True):
            rid = int(ids[lo])
            if rid != self._run_id:
                if self._run_id is not None or self._from_start:
                    W = T.shape[1]
                    self._carry = BranchCarry.straight(W) if rid != 0 else BranchCarry.unknown(W)
                self._run_id = rid
            on[lo:hi], T_at[lo:hi], extra[lo:hi], self._carry = heating_branch(
                T[lo:hi], self.spacing_s, self.period_s, self._carry, self.rig, wire
            )
        return on, T_at, extra
