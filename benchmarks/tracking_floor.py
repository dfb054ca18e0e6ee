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
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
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


if __name__ == "__main__":
    main()
