"""The simulated rig, advanced a block of ticks at a time as a pure function.

Per tick k and wire w (SPEC, "The simulated rig"):

    dT/dt = a1(xbar) R I^2 s(t) - a2 (T - T_amb)

with s the switch state and xbar the power I^2 s averaged over the last
`power_window_s`. It is integrated exactly for the tick-wise constant input:
y[k+1] = alpha y[k] + beta u[k], y = T - T_amb, alpha = exp(-a2 dt),
beta = (1 - alpha) / a2. The RTD lags the wire by a first-order filter, adds
white noise and quantises, converting at `conversion_hz` and holding between.
The true wire is the one-way wire with hysteresis (sim/hysteresis.py): each
wire carries its transformation history (xi, xi_S, xi_A0, xi_M0) from the
straightened start `hysteresis.STRAIGHT`, and each tick's strain under the
load (a constant stress, or the spring's equilibrium with it) is what the
encoder sees (Eq. 1, 2). The per-tick update is compiled
(`sim.hysteresis_jit.wire_ticks`, the batch simulator's too).

`advance` takes the noise as an input so that it stays pure; `SimRig` is the
thin owner of the state and the seeded generator, which draws one normal per
RTD conversion and wire (not per tick: a tenth of the draws at 50 Hz).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.signal import lfilter

from smalab.sim import constitutive, geometry, hysteresis, hysteresis_jit, thermal
from smalab.sim.params import LoadParams, RigParams, WireParams

Array = NDArray[np.float64]


@dataclass(frozen=True)
class PlantState:
    """The rig's state between blocks. Arrays have one entry per wire."""

    T_C: Array  # true wire temperature, °C
    lagged_C: Array  # RTD element temperature (lagged, before noise), °C
    reading_C: Array  # last RTD reading, held between conversions, °C
    power_hist_A2: Array  # I^2 s for the last (window - 1) ticks, shape (window-1, W)
    tick: int  # ticks since the start
    # Each wire's transformation history (sim.hysteresis.WireState), fractions in [0, 1].
    xi: Array  # martensite fraction
    xi_S: Array  # of which detwinned
    xi_A0: Array  # martensite where the current heating branch began
    xi_M0: Array  # martensite where the current cooling branch began

    def wire_state(self, w: int) -> hysteresis.WireState:
        return hysteresis.WireState(
            float(self.xi[w]), float(self.xi_S[w]), float(self.xi_A0[w]), float(self.xi_M0[w])
        )


@dataclass(frozen=True)
class Block:
    """What a block of n ticks produced; arrays are shape (n, W)."""

    T_true_C: Array  # at the end of each tick
    T_meas_C: Array  # the RTD reading available at the end of each tick
    encoder_counts: NDArray[np.int64]
    strain_true: Array
    power_A2: Array  # I^2 s(t) during each tick


def window_ticks(rig: RigParams) -> int:
    return max(1, round(rig.thermal.power_window_s / rig.tick_s))


def conversion_ticks(rig: RigParams) -> int:
    return max(1, round(1.0 / (rig.rtd.conversion_hz * rig.tick_s)))


def check_load(load: LoadParams, wire: WireParams) -> None:
    """Refuse a spring so stiff that the per-tick equilibrium iteration would not contract.

    The map eps -> strain(respond(state, T, sigma(eps))) has slope k d(eps)/d(sigma), and
    d(eps)/d(sigma) is at most eps_L a_A/C_A on heating (Eq. 7's xi_A0 f_A, scaled by
    xi_S/xi <= 1), eps_L pi/(2 (sigma_f^cr - sigma_s^cr)) where the load detwins (Brinson's
    S; only if the spring's stress, at most sigma_pre + k eps_L, reaches sigma_s^cr), 0 on
    cooling (g_M has no stress), plus the elastic 1/E_M. A gain below 0.5 contracts."""
    if load.kind != "spring":
        return
    slope = wire.eps_L * constitutive.tanaka_a_A(wire) / wire.C_A_MPa_per_C
    if load.sigma_MPa + load.stiffness_MPa * wire.eps_L > wire.sigma_s_cr_MPa:
        slope = max(slope, wire.eps_L * math.pi / (2.0 * (wire.sigma_f_cr_MPa - wire.sigma_s_cr_MPa)))
    gain = load.stiffness_MPa * (slope + 1.0 / wire.E_M_MPa)
    if gain >= 0.5:
        raise ValueError(
            f"spring stiffness {load.stiffness_MPa} MPa is too stiff for this wire "
            f"(limit {0.5 * load.stiffness_MPa / gain:.0f} MPa per unit strain)"
        )


def equilibrium_strain(T_C: Array, load: LoadParams, wire: WireParams) -> Array:
    """The strain of the wire on its heating curve at temperature T under the load (outer fibre):
    the straightened wire heated to T, each T on its own (no history; the hysteretic wire
    heated monotonically from STRAIGHT shows exactly this)."""
    if load.kind == "constant":
        return constitutive.strain(T_C, load.sigma_MPa, wire)
    # Spring: eps = strain(T, sigma_pre + k (eps_L - eps)); a contraction (check_load).
    eps = constitutive.strain(T_C, load.sigma_MPa, wire)
    for _ in range(hysteresis_jit.SPRING_ITERATIONS):
        sigma = load.sigma_MPa + load.stiffness_MPa * (wire.eps_L - eps)
        eps = constitutive.strain(T_C, sigma, wire)
    return eps


def counts_from_strain(eps: Array, rig: RigParams) -> NDArray[np.int64]:
    """What the encoder reads with the true wire at strain eps (Eqs. 1, 2, quantised)."""
    kappa = geometry.curvature_from_strain(eps, rig.true_wire)
    return geometry.quantise_angle(geometry.angle_from_curvature(kappa, rig.encoder), rig.encoder)


def encoder_counts(T_C: Array, rig: RigParams) -> NDArray[np.int64]:
    """What the encoder reads with the straightened true wire brought to T (its heating curve:
    the rig's start, and the firmware plant's model); a run's own counts are in its Blocks."""
    return counts_from_strain(equilibrium_strain(T_C, rig.load, rig.true_wire), rig)


def wire_strains(T_C: Array, state: PlantState, rig: RigParams) -> tuple[Array, Array]:
    """The true strain per tick (n, W) of the hysteretic wires taken through T_C from `state`'s
    wire states, and those states after the last tick (W, 4: xi, xi_S, xi_A0, xi_M0)."""
    wires = np.ascontiguousarray(np.stack([state.xi, state.xi_S, state.xi_A0, state.xi_M0], axis=1))
    eps = hysteresis_jit.wire_ticks(
        np.ascontiguousarray(T_C, dtype=np.float64),
        wires,
        hysteresis_jit.load_vector(rig.load),
        hysteresis_jit.wire_vector(rig.true_wire),
    )
    return np.asarray(eps, dtype=np.float64), wires


def initial_state(rig: RigParams) -> PlantState:
    """The rig at rest at ambient."""
    w = rig.n_wires
    amb = np.full(w, rig.ambient_C)
    reading = amb if rig.rtd.quant_C == 0 else np.round(amb / rig.rtd.quant_C) * rig.rtd.quant_C
    return PlantState(
        T_C=amb.copy(),
        lagged_C=amb.copy(),
        reading_C=np.asarray(reading, dtype=np.float64),
        power_hist_A2=np.zeros((window_ticks(rig) - 1, w)),
        tick=0,
        xi=np.full(w, hysteresis.STRAIGHT.xi),
        xi_S=np.full(w, hysteresis.STRAIGHT.xi_S),
        xi_A0=np.full(w, hysteresis.STRAIGHT.xi_A0),
        xi_M0=np.full(w, hysteresis.STRAIGHT.xi_M0),
    )


def advance(
    state: PlantState, rig: RigParams, switch: NDArray[np.bool_], noise_C: Array
) -> tuple[PlantState, Block]:
    """Advance the rig by len(switch) ticks; switch and noise_C are shape (n, W).

    noise_C is standard-normal noise (scaled here by the RTD's sigma), one per
    tick and wire, whether or not a conversion falls on that tick.
    """
    n = switch.shape[0]
    th = rig.thermal
    dt = rig.tick_s
    power = switch.astype(np.float64) * (rig.current_A**2)  # I^2 s, A^2

    # xbar: the power averaged over the window ending at each tick.
    win = window_ticks(rig)
    ext = np.concatenate([state.power_hist_A2, power], axis=0)
    csum = np.concatenate([np.zeros((1, power.shape[1])), np.cumsum(ext, axis=0)], axis=0)
    xbar = (csum[win:] - csum[:-win]) / win

    u = thermal.a1(xbar, th) * th.R_ohm * power  # heating rate, °C/s
    alpha = math.exp(-th.a2_per_s * dt)
    beta = (1.0 - alpha) / th.a2_per_s
    y0 = state.T_C - rig.ambient_C
    y, _ = lfilter([beta], [1.0, -alpha], u, axis=0, zi=(alpha * y0)[None, :])
    T_true = y + rig.ambient_C

    # RTD element: first-order lag behind the wire.
    if rig.rtd.lag_s > 0:
        gamma = math.exp(-dt / rig.rtd.lag_s)
        lagged, _ = lfilter(
            [1.0 - gamma], [1.0, -gamma], T_true, axis=0, zi=(gamma * state.lagged_C)[None, :]
        )
    else:
        lagged = T_true.copy()
    raw = lagged + rig.rtd.noise_C * noise_C
    if rig.rtd.quant_C > 0:
        raw = np.round(raw / rig.rtd.quant_C) * rig.rtd.quant_C
    # Conversions complete at ticks whose global index is a multiple of conv.
    conv = conversion_ticks(rig)
    ticks = state.tick + 1 + np.arange(n)
    converted = ticks % conv == 0
    idx = np.where(converted, np.arange(n), -1)
    last = np.maximum.accumulate(idx)
    reading = np.where((last >= 0)[:, None], raw[np.maximum(last, 0)], state.reading_C[None, :])

    eps_true, wires = wire_strains(T_true, state, rig)
    counts = counts_from_strain(eps_true, rig)

    new_state = PlantState(
        T_C=T_true[-1].copy(),
        lagged_C=lagged[-1].copy(),
        reading_C=reading[-1].copy(),
        power_hist_A2=ext[len(ext) - (win - 1) :].copy() if win > 1 else ext[:0].copy(),
        tick=state.tick + n,
        xi=wires[:, hysteresis_jit.XI].copy(),
        xi_S=wires[:, hysteresis_jit.XI_S].copy(),
        xi_A0=wires[:, hysteresis_jit.XI_A0].copy(),
        xi_M0=wires[:, hysteresis_jit.XI_M0].copy(),
    )
    block = Block(
        T_true_C=T_true,
        T_meas_C=reading,
        encoder_counts=counts,
        strain_true=eps_true,
        power_A2=power,
    )
    return new_state, block


class SimRig:
    """Owns the plant state and the seeded noise; everything else is `advance`."""

    def __init__(self, rig: RigParams, seed: int = 0) -> None:
        check_load(rig.load, rig.true_wire)
        self.params = rig
        self.seed = seed
        self._rng = np.random.default_rng(seed)
        self.state = initial_state(rig)
        # Compile (or load from the cache) the wire's per-tick update now, not in the first step.
        wire_strains(self.state.T_C[None, :], self.state, rig)

    def step(self, switch: NDArray[np.bool_]) -> Block:
        """Advance by len(switch) ticks with the given switch states (n, W)."""
        sw = np.asarray(switch, dtype=np.bool_)
        if sw.ndim != 2 or sw.shape[1] != self.params.n_wires:
            raise ValueError(f"switch must be shape (n, {self.params.n_wires}), got {sw.shape}")
        # One normal per conversion and wire (the only ticks whose noise is read),
        # tick-major: the batch simulator (sim.batch) draws the same stream.
        converted = (self.state.tick + 1 + np.arange(sw.shape[0])) % conversion_ticks(self.params) == 0
        noise = np.zeros(sw.shape)
        noise[converted] = self._rng.standard_normal((int(np.count_nonzero(converted)), sw.shape[1]))
        self.state, block = advance(self.state, self.params, sw, noise)
        return block

    @property
    def reading_C(self) -> Array:
        """The RTD reading now, °C per wire."""
        return self.state.reading_C
