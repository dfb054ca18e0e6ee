"""The lowest RMS tracking error any controller can reach on a trajectory (issue 12 §2).

    python -m benchmarks.tracking_floor [--iterations 5000]

The paper's figure for a sampled trajectory is the RMS of the RTD reading minus
the 2 s zero-order-hold staircase. The reading is the wire's temperature seen
through the RTD's first-order lag (0.3 s) plus white noise (σ 0.02 °C,
quantised to 0.01 °C). Heating is bounded, cooling is passive (Eq. 8:
dT/dt = u - a2 (T - T_amb) with 0 <= u <= u_max), so the reading cannot jump
with the staircase. With the trajectory known in advance, the best plan of the
heating rate u(t) is a box-constrained linear least-squares problem:

    minimise  sum_k (m_k - s_k)^2   over 0 <= u_k <= u_max,

with m the lagged temperature (Eq. 8 integrated exactly per 20 ms step, the RTD
lag likewise) and s the staircase, from the equilibrium at its first value. It is
solved with FISTA (accelerated projected gradient; the operator and its adjoint
are two first-order recursions, scipy.signal.lfilter). The noise adds on top: a
reading's noise is independent of the lagged temperature at that instant, so no
causal controller's expected mean square goes below the plan's plus
σ^2 + q^2/12.

u_max is the heating rate at full power. Eq. 12's a1(x) falls with the power x
averaged over the last second, so a short burst after low duty heats faster than
full power held: a1(I^2) R I^2 (3.05 °C/s with the paper's plant) is what full
power sustains, a1(0) R I^2 (16 °C/s) what no burst can exceed. The floor with
the second is a strict lower bound; with the first, the bound for a plant that
heats as Eq. 12 says in the steady state.

The third bound (`window_floor`) keeps Eq. 12's window: the switch is on or
off per 2 ms tick and a1 falls with the power averaged over the last second
(N ticks), so within any run of L <= N consecutive ticks the m-th tick that
is on has at least m on-ticks in its window and heats at most
R I^2 a1(I^2 m / N) dt; summed, the heat of the run is at most
R * A1(X) with X = I^2 (on-ticks in the run) / N and A1(X) = the integral of
a1 from 0 to X: a concave function of the run's power, so the set of
(heat, power) sequences that satisfy it for every run of L ticks is convex.
Each 20 ms step gets a heating rate h_j and an on-share S_j in [0, 1]; the
runs are the steps' windows of L = 1, 2, 5, 10, 25, 50 steps, A1 by tangent
cuts (each above the concave A1, so the set only grows). Minimising the same
least squares over that set is a convex QP (Clarabel); its bound is certified from the
solver's dual point z (inequalities' multipliers clipped to >= 0) by weak
duality, computed here, not taken from the solver: f* >= min over a box that
holds every feasible x of f(x) + z . (A x - b), which separates per variable
(the box: 0 <= h <= the one-step bound, 0 <= S <= 1, the states between 0 and
their largest rise, the running sums between 0 and their totals). What it gives
away: each run may count its power from zero (the on-ticks just before it
are not charged), and within a step the heat is taken at a constant rate, as
in the first two bounds.

`charge_before=True` tightens it: each run shorter than the window is charged
with the power of the window's steps before it (the least concave majorant of
that convex charge: its chord), and each step's heat is bounded from below by
its on-share at a1 of the power its window can hold (so the on-share is no
longer free to be 1 everywhere, which the plain relaxation allows). What it
still gives away is the chord: a run after a second at a third of full power
is charged as if the fast part of Eq. 12 (c1 e^(-k1 x), most of a1 below
x = 0.4 A^2) were spread evenly over the window's power, when it is spent in
its first tenth; only a disjunction (a binary per run) would charge it.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from scipy import sparse
from scipy.signal import lfilter

from benchmarks.machine import describe
from smalab.backend.headless import RunSetup
from smalab.backend.trajectories import parse_json, sample
from smalab.sim import thermal
from smalab.sim.params import RigParams

Array = NDArray[np.float64]
EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
CASES = ("poly6_heating.json", "poly7_heating.json")


class LaggedPlant:
    """u (°C/s, held per step) -> the lagged temperature's rise above the room, from rest."""

    def __init__(self, a2_per_s: float, lag_s: float, dt_s: float) -> None:
        self.decay = math.exp(-a2_per_s * dt_s)  # Eq. 8 over one step
        self.gain = (1.0 - self.decay) / a2_per_s
        self.g = math.exp(-dt_s / lag_s) if lag_s > 0 else 0.0

    def forward(self, u: Array) -> Array:
        T = lfilter([self.gain], [1.0, -self.decay], u)
        return np.asarray(lfilter([1.0 - self.g], [1.0, -self.g], T), dtype=np.float64)

    def adjoint(self, r: Array) -> Array:
        return self.forward(r[::-1])[::-1]

    def free(self, rise0: float, n: int) -> Array:
        """The lagged rise with u = 0 from the equilibrium rise0 (wire and RTD at rest)."""
        T = rise0 * self.decay ** np.arange(1, n + 1)
        m, _ = lfilter([1.0 - self.g], [1.0, -self.g], T, zi=[self.g * rise0])
        return np.asarray(m, dtype=np.float64)


def best_plan(
    staircase_rise: Array, plant: LaggedPlant, u_max: float, iterations: int
) -> tuple[Array, Array, float]:
    """FISTA on the box-constrained least squares: (u, lagged rise, a certified lower
    bound of the minimum's sum of squares). The objective is convex, so the minimum is
    at least f(u) minus the Frank-Wolfe gap max over the box of <grad f(u), u - v>."""
    n = len(staircase_rise)
    b = staircase_rise - plant.free(float(staircase_rise[0]), n)
    impulse = plant.forward(np.r_[1.0, np.zeros(n - 1)])
    lipschitz = float(np.abs(impulse).sum()) ** 2  # ||A||^2 <= ||h||_1^2 for a causal convolution
    u = np.zeros(n)
    z = u.copy()
    t = 1.0
    for _ in range(iterations):
        u_next = np.clip(z - plant.adjoint(plant.forward(z) - b) / lipschitz, 0.0, u_max)
        t_next = (1.0 + math.sqrt(1.0 + 4.0 * t * t)) / 2.0
        z = u_next + (t - 1.0) / t_next * (u_next - u)
        u, t = u_next, t_next
    residual = plant.forward(u) - b
    grad = 2.0 * plant.adjoint(residual)
    gap = float(np.sum(grad * u - np.minimum(0.0, grad * u_max)))
    lower = max(0.0, float(np.sum(residual**2)) - gap)
    return u, plant.forward(u) + plant.free(float(staircase_rise[0]), n), lower


def floor_C(name: str, rig: RigParams, u_max: float, iterations: int) -> tuple[float, float, float]:
    """(the plan's tracking RMS, its certified lower bound, that bound with the RTD's
    noise and quantisation), °C."""
    traj = parse_json(json.loads((EXAMPLES / name).read_text()))
    ref = sample(traj, RunSetup(rig=rig).limits())
    dt = 1.0 / rig.rtd.conversion_hz
    n = round(ref.duration_s / dt)
    stairs = ref.reference_at(np.arange(n, dtype=np.float64) * dt + 1e-9)
    plant = LaggedPlant(rig.thermal.a2_per_s, rig.rtd.lag_s, dt)
    _, m, lower = best_plan(stairs - rig.ambient_C, plant, u_max, iterations)
    track = float(np.sqrt(np.mean(np.square(m + rig.ambient_C - stairs))))
    noise2 = rig.rtd.noise_C**2 + rig.rtd.quant_C**2 / 12.0
    return track, math.sqrt(lower / n), math.sqrt(lower / n + noise2)


WINDOW_RUNS = (1, 2, 5, 10, 25, 50)  # runs of steps the heat is bounded over (50 steps: 1 s)


def _A1(x: Array | float, rig: RigParams) -> Array:
    """The integral of Eq. 12's a1 from 0 to x (A^2): the heat bound's concave function."""
    th = rig.thermal
    return np.asarray(
        th.a1_c1 / th.a1_k1_per_A2 * (1.0 - np.exp(-th.a1_k1_per_A2 * np.asarray(x)))
        + th.a1_c2 / th.a1_k2_per_A2 * (1.0 - np.exp(-th.a1_k2_per_A2 * np.asarray(x)))
    )


def window_problem(
    stairs_rise: Array,
    rig: RigParams,
    runs: tuple[int, ...] = WINDOW_RUNS,
    tangents: int = 8,
    *,
    charge_before: bool = False,
) -> tuple[sparse.csc_matrix, Array, int, dict[str, int]]:
    """The relaxation's constraints A x + s = b (s: n_eq zeros, then >= 0) over
    x = [h, S, T, m, CS, CH] (per step; T, m, CS, CH one longer: states and running sums).
    charge_before: also charge each run shorter than the window with the on-share of the
    window's steps before it (`_charged_cuts`)."""
    th, I2 = rig.thermal, rig.current_A**2
    dt = 1.0 / rig.rtd.conversion_hz
    n = len(stairs_rise)
    per_window = max(1, round(th.power_window_s / dt))  # steps in Eq. 12's window
    alpha = math.exp(-th.a2_per_s * dt)
    beta = (1.0 - alpha) / th.a2_per_s
    g = math.exp(-dt / rig.rtd.lag_s) if rig.rtd.lag_s > 0 else 0.0
    off = {"h": 0, "S": n, "T": 2 * n, "m": 3 * n + 1, "CS": 4 * n + 2, "CH": 5 * n + 3, "nv": 6 * n + 4}
    rows: list[Array] = []
    cols: list[Array] = []
    vals: list[Array] = []
    rhs: list[Array] = []
    count = 0

    def add(terms: list[tuple[Array, float | Array]], b: Array) -> None:
        nonlocal count
        k = len(b)
        for c, v in terms:
            rows.append(count + np.arange(k))
            cols.append(np.asarray(c))
            vals.append(np.broadcast_to(np.asarray(v, dtype=np.float64), (k,)))
        rhs.append(np.asarray(b, dtype=np.float64))
        count += k

    j = np.arange(n)
    one = np.zeros(1, dtype=np.int64)
    r0 = float(stairs_rise[0])
    add([(off["T"] + one, 1.0)], np.array([r0]))  # at rest at the first value
    add([(off["m"] + one, 1.0)], np.array([r0]))
    add([(off["T"] + j + 1, 1.0), (off["T"] + j, -alpha), (off["h"] + j, -beta)], np.zeros(n))  # Eq. 8
    add([(off["m"] + j + 1, 1.0), (off["m"] + j, -g), (off["T"] + j + 1, g - 1.0)], np.zeros(n))  # lag
    add([(off["CS"] + one, 1.0)], np.zeros(1))
    add([(off["CH"] + one, 1.0)], np.zeros(1))
    add([(off["CS"] + j + 1, 1.0), (off["CS"] + j, -1.0), (off["S"] + j, -1.0)], np.zeros(n))
    add([(off["CH"] + j + 1, 1.0), (off["CH"] + j, -1.0), (off["h"] + j, -dt)], np.zeros(n))
    n_eq = count
    add([(off["h"] + j, -1.0)], np.zeros(n))
    add([(off["S"] + j, -1.0)], np.zeros(n))
    add([(off["S"] + j, 1.0)], np.ones(n))
    for L in runs:
        if L > per_window:
            raise ValueError(f"a run of {L} steps is longer than Eq. 12's window ({per_window})")
        e = np.arange(L, n + 1)
        x_max = I2 * L / per_window
        for i in range(tangents):
            xi = x_max * (i / (tangents - 1)) ** 2
            a1_xi = float(
                th.a1_c1 * math.exp(-th.a1_k1_per_A2 * xi) + th.a1_c2 * math.exp(-th.a1_k2_per_A2 * xi)
            )
            slope = th.R_ohm * a1_xi * I2 / per_window  # per unit of summed on-share
            cut = th.R_ohm * (float(_A1(xi, rig)) - a1_xi * xi)
            add(
                [
                    (off["CH"] + e, 1.0),
                    (off["CH"] + e - L, -1.0),
                    (off["CS"] + e, -slope),
                    (off["CS"] + e - L, slope),
                ],
                np.full(len(e), cut),
            )
        if charge_before and L < per_window:
            for terms, b in _charged_cuts(L, n, rig, off, tangents):
                add(terms, b)
    if charge_before:
        for terms, b in _heat_floor_cuts(n, rig, off):
            add(terms, b)
    A = sparse.csc_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(count, off["nv"])
    )
    return A, np.concatenate(rhs), n_eq, off


def _charged_cuts(
    L: int, n: int, rig: RigParams, off: dict[str, int], tangents: int
) -> list[tuple[list[tuple[Array, float | Array]], Array]]:
    """Cuts for the runs of L steps that also charge the on-ticks before the run.

    A tick of a run of L steps (L < the window's N steps) still has in its window
    every on-tick of the N - L steps before the run; with Q their power (I^2 times
    their on-share over N) and X the run's, its m-th on-tick heats at most
    R I^2 dt a1(I^2 m / N + Q), so the run's heat is at most R (A1(X + Q) - A1(Q)).
    That is convex in Q; its least concave majorant over Q in [0, B], B = I^2 (N - L) / N,
    replaces -A1(Q) by the chord -A1(B) Q / B (A1 concave and A1(0) = 0: A1(Q) >= that
    chord). A1(X + Q), the window's power, by tangent cuts as in window_problem. Near the
    start the steps before the first count as off (a smaller Q only loosens the cut).
    """
    th, I2 = rig.thermal, rig.current_A**2
    dt = 1.0 / rig.rtd.conversion_hz
    N = max(1, round(th.power_window_s / dt))
    B = I2 * (N - L) / N
    chord = th.R_ohm * float(_A1(B, rig)) / B * I2 / N  # per unit of on-share before the run
    e = np.arange(L + 1, n + 1)  # runs with at least one step before them
    q0 = np.maximum(e - N, 0)
    cuts: list[tuple[list[tuple[Array, float | Array]], Array]] = []
    for i in range(tangents):
        xi = I2 * (i / (tangents - 1)) ** 2
        a1_xi = float(th.a1_c1 * math.exp(-th.a1_k1_per_A2 * xi) + th.a1_c2 * math.exp(-th.a1_k2_per_A2 * xi))
        slope = th.R_ohm * a1_xi * I2 / N
        cut = th.R_ohm * (float(_A1(xi, rig)) - a1_xi * xi)
        terms: list[tuple[Array, float | Array]] = [
            (off["CH"] + e, 1.0),
            (off["CH"] + e - L, -1.0),
            (off["CS"] + e, -slope),
            (off["CS"] + q0, slope - chord),
            (off["CS"] + e - L, chord),
        ]
        cuts.append((terms, np.full(len(e), cut)))
    return cuts


def _heat_floor_cuts(
    n: int,
    rig: RigParams,
    off: dict[str, int],
    points: tuple[float, ...] = (0.1, 0.3, 0.6, 1.0, 1.5, 2.0, 3.0, 4.0),
) -> list[tuple[list[tuple[Array, float | Array]], Array]]:
    """Cuts from below: step j's on-ticks heat at least R I^2 a1(W_j) each, W_j = I^2 times
    the on-share of the 51 steps that hold their windows over N (>= their power, a1 falling):
    h_j >= R I^2 S_j a1(W_j). With a1's tangent at W0 below it (a1 convex) and
    S W <= min(I^2 S, W) (S <= 1, W <= I^2 times the window): h_j >= R I^2 (S_j (a1(W0) -
    a1'(W0) W0) + a1'(W0) min(I^2 S_j, W_j)), two linear cuts per point (a1' < 0).
    Without these, the on-share S is free to be 1 everywhere (it only loosens the cuts above)."""
    th, I2 = rig.thermal, rig.current_A**2
    dt = 1.0 / rig.rtd.conversion_hz
    N = max(1, round(th.power_window_s / dt))
    j = np.arange(n)
    lo = np.maximum(j - N, 0)
    k = R_I2 = th.R_ohm * I2  # °C/s at full power per unit a1
    cuts: list[tuple[list[tuple[Array, float | Array]], Array]] = []
    for w0 in points:
        a = float(th.a1_c1 * math.exp(-th.a1_k1_per_A2 * w0) + th.a1_c2 * math.exp(-th.a1_k2_per_A2 * w0))
        da = float(
            -th.a1_k1_per_A2 * th.a1_c1 * math.exp(-th.a1_k1_per_A2 * w0)
            - th.a1_k2_per_A2 * th.a1_c2 * math.exp(-th.a1_k2_per_A2 * w0)
        )
        base = k * (a - da * w0)  # per unit of S_j
        # with min = I^2 S_j:  R I^2 S_j (a - da w0 + da I^2) - h_j <= 0
        cuts.append(([(off["S"] + j, base + R_I2 * da * I2), (off["h"] + j, -1.0)], np.zeros(n)))
        # with min = W_j = I^2 (CS[j+1] - CS[lo]) / N
        cuts.append(
            (
                [
                    (off["S"] + j, base),
                    (off["CS"] + j + 1, R_I2 * da * I2 / N),
                    (off["CS"] + lo, -R_I2 * da * I2 / N),
                    (off["h"] + j, -1.0),
                ],
                np.zeros(n),
            )
        )
    return cuts


def window_floor(
    stairs_rise: Array, rig: RigParams, runs: tuple[int, ...] = WINDOW_RUNS, *, charge_before: bool = False
) -> tuple[float, float]:
    """(the relaxation's optimum by Clarabel, its certified lower bound by weak duality), both
    as sums of squares of the lagged rise against stairs_rise (one per 20 ms step)."""
    import clarabel

    A, b, n_eq, off = window_problem(stairs_rise, rig, runs, charge_before=charge_before)
    n, nv = len(stairs_rise), A.shape[1]
    m_idx = off["m"] + np.arange(n)
    P = sparse.csc_matrix((np.full(n, 2.0), (m_idx, m_idx)), shape=(nv, nv))
    q = np.zeros(nv)
    q[m_idx] = -2.0 * stairs_rise
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = 1e-11  # a tight dual point: the bound below is its
    settings.tol_feas = 1e-11  # Lagrangian, so the dual residual costs bound times box width
    cones = [clarabel.ZeroConeT(n_eq), clarabel.NonnegativeConeT(A.shape[0] - n_eq)]
    sol = clarabel.DefaultSolver(P, q, A, b, cones, settings).solve()
    x, z = np.asarray(sol.x), np.asarray(sol.z)
    z[n_eq:] = np.maximum(z[n_eq:], 0.0)
    residual = x[m_idx] - stairs_rise
    f = float(residual @ residual)
    lo, hi = _box(stairs_rise, rig, off)
    c = q + A.T @ z  # the Lagrangian's linear part; its quadratic part is P's diagonal
    p = P.diagonal()
    x_min = np.where(p > 0, np.clip(-c / np.where(p > 0, p, 1.0), lo, hi), np.where(c > 0, lo, hi))
    lagrangian = float(0.5 * p @ (x_min**2) + c @ x_min - b @ z)
    return f, max(0.0, lagrangian + float(stairs_rise @ stairs_rise))


def _box(stairs_rise: Array, rig: RigParams, off: dict[str, int]) -> tuple[Array, Array]:
    """Bounds that every feasible point of window_problem meets (for the dual bound)."""
    th, I2 = rig.thermal, rig.current_A**2
    dt = 1.0 / rig.rtd.conversion_hz
    n = len(stairs_rise)
    per_window = max(1, round(th.power_window_s / dt))
    h_max = th.R_ohm * float(_A1(I2 / per_window, rig)) / dt  # the one-step run's bound, °C/s
    T_max = max(float(stairs_rise[0]), h_max / th.a2_per_s)
    lo, hi = np.zeros(off["nv"]), np.zeros(off["nv"])
    hi[off["h"] : off["S"]] = h_max
    hi[off["S"] : off["T"]] = 1.0
    hi[off["T"] : off["CS"]] = T_max  # T and m: from 0 (heating is never negative) to T_max
    steps = np.arange(n + 1, dtype=np.float64)  # a running sum holds at most its steps' worth
    hi[off["CS"] : off["CH"]] = steps
    hi[off["CH"] :] = steps * dt * h_max
    return lo, hi


def window_floor_C(name: str, rig: RigParams, *, charge_before: bool = False) -> tuple[float, float]:
    """(the certified bound of the lagged reading vs the staircase with Eq. 12's window,
    that bound with the RTD's noise and quantisation), °C, per 20 ms step."""
    traj = parse_json(json.loads((EXAMPLES / name).read_text()))
    ref = sample(traj, RunSetup(rig=rig).limits())
    dt = 1.0 / rig.rtd.conversion_hz
    n = round(ref.duration_s / dt)
    stairs = ref.reference_at(np.arange(n, dtype=np.float64) * dt + 1e-9)
    _, lower = window_floor(stairs - rig.ambient_C, rig, charge_before=charge_before)
    noise2 = rig.rtd.noise_C**2 + rig.rtd.quant_C**2 / 12.0
    return math.sqrt(lower / n), math.sqrt(lower / n + noise2)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=20000)
    args = parser.parse_args()
    print(f"machine: {describe()}")
    rig = RigParams()
    th, I2 = rig.thermal, rig.current_A**2
    sustained = float(thermal.steady_rise(I2, th)) * th.a2_per_s  # a1(I^2) R I^2
    burst = (th.a1_c1 + th.a1_c2) * th.R_ohm * I2  # a1(0) R I^2
    noise = math.sqrt(rig.rtd.noise_C**2 + rig.rtd.quant_C**2 / 12.0)
    print(f"noise floor: sqrt(sigma^2 + q^2/12) = {noise:.4f} °C (any trajectory)")
    for name in CASES:
        for label, u_max in (("full power held", sustained), ("no burst faster", burst)):
            track, lower, total = floor_C(name, rig, u_max, args.iterations)
            print(
                f"{name}: heating <= {u_max:.2f} °C/s ({label}): best plan's lagged reading vs "
                f"staircase {track:.4f} °C (certified >= {lower:.4f}); with the noise >= {total:.4f} °C"
            )
        lower, total = window_floor_C(name, rig)
        print(
            f"{name}: Eq. 12's 1 s window (each run of <= 1 s heats at most R A1(its power)): "
            f"certified >= {lower:.4f} °C; with the noise >= {total:.4f} °C"
        )
        lower, total = window_floor_C(name, rig, charge_before=True)
        print(
            f"{name}: the same, each run charged with the window's power before it and each "
            f"step's heat bounded below: certified >= {lower:.4f} °C; with the noise >= {total:.4f} °C"
        )


if __name__ == "__main__":
    main()
