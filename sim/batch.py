"""The simulated rig's physics, one scalar at a time, compiled: the batch simulator's plant.

The same equations as `sim.rig.advance` and `sim.constitutive` / `sim.geometry`
(which work on whole arrays), written per tick and per wire so that a
compiled loop (numba) can run thousands of independent runs without
touching Python between ticks. Pure: no clock, no I/O, no random draws
(the noise comes in as numbers). `backend.batch` drives them.

Parameters travel as flat float arrays; the `PLANT_*`, `WIRE_*`, `ENC_*`
and `LOAD_*` constants name their slots. `plant_vector`, `wire_vector`,
`encoder_vector` and `load_vector` fill them from the dataclasses, with the
derived constants (alpha, beta, gamma) computed exactly as `sim.rig` does.
The wire's hysteresis per tick (its true strain) is `sim.hysteresis_jit.tick`,
the same function `sim.rig.advance` runs; `strain` here is the heating law
alone (no history; the model strain, `backend.derived.model_strain`, is the
hysteretic model wire, `tick` too).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smalab.sim import thermal
from smalab.sim.hysteresis_jit import LOAD_SIGMA as LOAD_SIGMA  # the load's and the wire's slots
from smalab.sim.hysteresis_jit import LOAD_SLOTS as LOAD_SLOTS
from smalab.sim.hysteresis_jit import (
    WIRE_A_F,
    WIRE_A_S,
    WIRE_C_A,
    WIRE_D,
    WIRE_E_A,
    WIRE_E_M,
    WIRE_EPS_L,
    WIRE_LAW,
    WIRE_R0,
    WIRE_SIGMA0,
)
from smalab.sim.hysteresis_jit import WIRE_SLOTS as WIRE_SLOTS
from smalab.sim.hysteresis_jit import load_vector as load_vector
from smalab.sim.hysteresis_jit import wire_vector as wire_vector
from smalab.sim.kernel_jit import kernel_jit
from smalab.sim.params import EncoderParams, RigParams
from smalab.sim.rig import conversion_ticks, window_ticks

Array = NDArray[np.float64]

LN_100 = math.log(100.0)
TWO_PI = 2.0 * np.pi

# Plant slots (one rig).
PLANT_TICK_S = 0
PLANT_AMBIENT_C = 1
PLANT_I2_A2 = 2  # current_A ** 2
PLANT_R_OHM = 3
PLANT_C1 = 4
PLANT_K1 = 5
PLANT_C2 = 6
PLANT_K2 = 7
PLANT_ALPHA = 8  # exp(-a2 dt), Eq. 8 integrated over a tick
PLANT_BETA = 9  # (1 - alpha) / a2
PLANT_LAG_S = 10
PLANT_GAMMA = 11  # exp(-dt / lag): the RTD's first-order lag over a tick
PLANT_ONE_MINUS_GAMMA = 12
PLANT_NOISE_C = 13
PLANT_QUANT_C = 14
PLANT_WINDOW = 15  # power window in ticks (as a float)
PLANT_CONVERSION = 16  # ticks per RTD conversion (as a float)
PLANT_SLOTS = 17

ENC_L = 0
ENC_X = 1
ENC_Y = 2
ENC_CPR = 3
ENC_SLOTS = 4


def plant_vector(rig: RigParams) -> Array:
    """The rig's plant constants, computed as `sim.rig.advance` computes them."""
    th, rtd, dt = rig.thermal, rig.rtd, rig.tick_s
    alpha = math.exp(-th.a2_per_s * dt)
    gamma = math.exp(-dt / rtd.lag_s) if rtd.lag_s > 0 else 0.0
    out = np.zeros(PLANT_SLOTS)
    out[PLANT_TICK_S] = dt
    out[PLANT_AMBIENT_C] = rig.ambient_C
    out[PLANT_I2_A2] = rig.current_A**2
    out[PLANT_R_OHM] = th.R_ohm
    out[PLANT_C1], out[PLANT_K1] = th.a1_c1, th.a1_k1_per_A2
    out[PLANT_C2], out[PLANT_K2] = th.a1_c2, th.a1_k2_per_A2
    out[PLANT_ALPHA] = alpha
    out[PLANT_BETA] = (1.0 - alpha) / th.a2_per_s
    out[PLANT_LAG_S] = rtd.lag_s
    out[PLANT_GAMMA] = gamma
    out[PLANT_ONE_MINUS_GAMMA] = 1.0 - gamma
    out[PLANT_NOISE_C] = rtd.noise_C
    out[PLANT_QUANT_C] = rtd.quant_C
    out[PLANT_WINDOW] = window_ticks(rig)
    out[PLANT_CONVERSION] = conversion_ticks(rig)
    return out


def encoder_vector(enc: EncoderParams) -> Array:
    return np.array([enc.L_cm, enc.x_cm, enc.y_cm, float(enc.counts_per_rev)])


def heating_table(rig: RigParams) -> Array:
    """The heating rate (°C/s) of a switched-on tick, by how many of the window's ticks are on
    (0..window): a1(xbar) R I^2 with xbar = count I^2 / window (Eqs. 8, 12), computed with
    numpy as sim.rig.advance computes it, so the compiled loop needs no exp per tick."""
    win = window_ticks(rig)
    I2 = rig.current_A**2
    xbar = np.arange(win + 1, dtype=np.float64) * I2 / win
    return np.asarray(thermal.a1(xbar, rig.thermal) * rig.thermal.R_ohm * I2, dtype=np.float64)


def _jit(fn: Any) -> Any:
    return kernel_jit(fn)


@_jit
def a1(x: float, p: Array) -> float:
    """Eq. 12: a1(x) = c1 exp(-k1 x) + c2 exp(-k2 x), °C/J."""
    return float(p[PLANT_C1] * np.exp(-p[PLANT_K1] * x) + p[PLANT_C2] * np.exp(-p[PLANT_K2] * x))


@_jit
def strain(T: float, sigma: float, w: Array) -> float:
    """Eq. 3 with Eq. 7 (Tanaka) or Eq. 6 (Liang-Rogers) and Eq. 4: strain still to recover."""
    if w[WIRE_LAW] == 0.0:
        a_A = LN_100 / (w[WIRE_A_F] - w[WIRE_A_S])
        b_A = a_A / w[WIRE_C_A]
        xi = np.exp(min(a_A * (w[WIRE_A_S] - T) + b_A * sigma, 0.0))
    else:
        a_A = np.pi / (w[WIRE_A_F] - w[WIRE_A_S])
        b_A = -a_A / w[WIRE_C_A]
        phase = min(max(a_A * (T - w[WIRE_A_S]) + b_A * sigma, 0.0), np.pi)
        xi = 0.5 * (np.cos(phase) + 1.0)
    E = w[WIRE_E_A] + xi * (w[WIRE_E_M] - w[WIRE_E_A])
    return float(w[WIRE_EPS_L] * xi + (sigma - w[WIRE_SIGMA0]) / E)


@_jit
def encoder_counts(eps: float, w: Array, enc: Array) -> float:
    """sim.rig.counts_from_strain: the true strain (sim.hysteresis_jit.tick) to the encoder's
    count: Eq. 1 then Eq. 2 solved for the angle, quantised (a whole number)."""
    k = 1.0 / w[WIRE_R0] - 2.0 * eps / w[WIRE_D]
    L, x, y = enc[ENC_L], enc[ENC_X], enc[ENC_Y]
    A = 2.0 * L * k * x
    B = 2.0 * L * (k * y - 1.0)
    C = 2.0 * y - k * (L * L + x * x + y * y)
    ratio = min(max(C / np.hypot(A, B), -1.0), 1.0)
    theta = np.arctan2(B, A) + np.arccos(ratio)
    return float(np.rint(theta * enc[ENC_CPR] / TWO_PI))


@_jit
def measured_strain(counts: float, enc: Array, w: Array) -> float:
    """sim.geometry.measured_strain: an encoder count to strain (Eq. 2, then Eq. 1)."""
    th = counts * (TWO_PI / enc[ENC_CPR])
    px = enc[ENC_L] * np.cos(th) + enc[ENC_X]
    py = enc[ENC_L] * np.sin(th) + enc[ENC_Y]
    kappa = 2.0 * py / (px * px + py * py)
    return float(0.5 * w[WIRE_D] * (1.0 / w[WIRE_R0] - kappa))


@_jit
def heating_rate(on_in_window: float, switched_on: bool, p: Array) -> float:
    """The tick's heating rate (°C/s): a1(xbar) R I^2 s, xbar the window's mean power (Eq. 8)."""
    if not switched_on:
        return 0.0
    xbar = on_in_window * p[PLANT_I2_A2] / p[PLANT_WINDOW]
    return float(a1(xbar, p) * p[PLANT_R_OHM] * p[PLANT_I2_A2])


@_jit
def quantised_reading(lagged: float, noise: float, p: Array) -> float:
    """An RTD conversion: the lagged element plus sigma * noise, rounded to the resolution."""
    raw = lagged + p[PLANT_NOISE_C] * noise
    if p[PLANT_QUANT_C] > 0.0:
        raw = np.rint(raw / p[PLANT_QUANT_C]) * p[PLANT_QUANT_C]
    return float(raw)
