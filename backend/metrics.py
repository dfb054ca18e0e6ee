"""The paper's figures of merit, computed from a run's per-tick arrays.

steps: RMS steady-state error, pooled over each step's interval from the
  moment the measured temperature first reaches the new setpoint until the
  next command (section 3.2, Fig. 13).
others: RMS tracking error of the measured temperature against the sampled
  reference, from the moment the measured temperature first reaches the
  reference's first value until the end. The run starts at ambient, below
  that value, and heats toward it; a wire that already starts at or above it
  (a warm room, a preheat that overshot) counts from the start.
A step's set-point is read at its last tick, not its first: the first tick's
time is a float sum that can land a hair before the boundary.
strain: RMS of model-predicted minus encoder-measured strain (Figs. 16, 18),
  over the same interval as the temperature figure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def rms(x: Array) -> float:
    return float(math.sqrt(float(np.mean(np.square(x))))) if len(x) else math.nan


def first_reach(T_meas: Array, target: float, start_value: float) -> int | None:
    """Index of the first sample at or past target, in the direction it lies."""
    hit = T_meas >= target if target >= start_value else T_meas <= target
    idx = np.flatnonzero(hit)
    return int(idx[0]) if len(idx) else None


@dataclass(frozen=True)
class Metrics:
    kind: str
    rms_temperature_error_C: float | None  # the paper's figure for this kind
    rms_temperature_error_true_C: float | None  # the same against the wire's true temperature
    rms_strain_error: float | None
    max_temperature_C: float
    counted_s: float  # how much of the run the figures cover
    steps_reached: int | None = None
    steps_total: int | None = None

    def to_dict(self) -> dict[str, float | int | str | None]:
        out: dict[str, float | int | str | None] = {}
        for key, value in self.__dict__.items():
            out[key] = None if isinstance(value, float) and not math.isfinite(value) else value
        return out


def held_off(T_true: Array, T_meas: Array) -> Metrics:
    """A wire held off for the run: no reference, so no errors; its hottest reading."""
    T = T_true if len(T_true) and np.isfinite(T_true).any() else T_meas
    return Metrics(
        kind="off",
        rms_temperature_error_C=None,
        rms_temperature_error_true_C=None,
        rms_strain_error=None,
        max_temperature_C=float(np.nanmax(T)) if len(T) and np.isfinite(T).any() else math.nan,
        counted_s=0.0,
    )


def compute(
    kind: str,
    t_s: Array,
    T_ref: Array,
    T_meas: Array,
    T_true: Array,
    strain_model: Array,
    strain_measured: Array,
    segment_starts_s: Array,
    tick_s: float,
) -> Metrics:
    """Metrics for one wire's run. Arrays are per tick; t_s is each tick's start."""
    n = len(t_s)
    mask = np.zeros(n, dtype=np.bool_)
    reached = 0
    if kind == "open_loop":
        mask[:] = True
    elif kind == "steps":
        bounds = np.searchsorted(t_s, segment_starts_s - 1e-9)
        bounds = np.append(bounds, n)
        for i in range(len(segment_starts_s)):
            a, b = int(bounds[i]), int(bounds[i + 1])
            if b <= a:
                continue
            start_value = float(T_meas[a - 1]) if a > 0 else float(T_meas[0])
            hit = first_reach(T_meas[a:b], float(T_ref[b - 1]), start_value)
            if hit is not None:
                mask[a + hit : b] = True
                reached += 1
    else:
        # Reached from below: the start value is taken as at most the target.
        target = float(T_ref[0]) if n else math.nan
        hit = first_reach(T_meas, target, min(float(T_meas[0]), target)) if n else None
        if hit is not None:
            mask[hit:] = True
    temp_err: float | None = None
    temp_err_true: float | None = None
    if kind != "open_loop":
        temp_err = rms(T_meas[mask] - T_ref[mask])
        temp_err_true = rms(T_true[mask] - T_ref[mask])
    strain_err = rms(strain_model[mask] - strain_measured[mask])
    return Metrics(
        kind=kind,
        rms_temperature_error_C=temp_err,
        rms_temperature_error_true_C=temp_err_true,
        rms_strain_error=strain_err,
        max_temperature_C=float(np.max(T_true)) if n else math.nan,
        counted_s=float(np.count_nonzero(mask) * tick_s),
        steps_reached=reached if kind == "steps" else None,
        steps_total=len(segment_starts_s) if kind == "steps" else None,
    )
