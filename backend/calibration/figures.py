"""The calibration's plots as PNG files, after the paper's Figs 7, 9, 11 and 12:
the data against the fitted curves. matplotlib's object API (`Figure`, no pyplot):
no global figure state, so fits may draw from any thread; no display needed."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

from smalab.backend.calibration.constitutive_fit import LawComparison
from smalab.backend.calibration.experiment import PlannedSegment, ThermalResult
from smalab.sim import constitutive, thermal
from smalab.sim.params import ThermalParams

Array = NDArray[np.float64]


def _response(t: Array, t_on: float, t_off: float, amb: float, rise: float, a2: float, lag: float) -> Array:
    """Eq. 11's first-order response to a held power, through the RTD's first-order lag."""

    def step(s: Array) -> Array:
        s = np.maximum(s, 0.0)
        if abs(1.0 - a2 * lag) < 1e-6 or lag <= 0:
            return np.asarray(1.0 - np.exp(-a2 * s))
        return np.asarray(1.0 - (np.exp(-a2 * s) - a2 * lag * np.exp(-s / lag)) / (1.0 - a2 * lag))

    return np.asarray(amb + rise * (step(t - t_on) - step(t - t_off)))


def thermal_figures(
    folder: Path,
    result: ThermalResult,
    plan: tuple[PlannedSegment, ...],
    t_traj_s: Array,
    T_meas_C: Array,
    fitted: ThermalParams,
    prior: ThermalParams,
    ff_line: tuple[float, float] | None = None,
) -> list[str]:
    """fig9.png (each segment against its fit), fig11.png (steady rise against x,
    Eq. 11/12), fig12.png (a1(x), Eq. 12, and the Eq. 13 line). Returns the names."""
    fit = result.fit
    names = []
    fig = Figure(figsize=(8, 4.5))
    ax = fig.subplots()
    ok = np.isfinite(t_traj_s) & (t_traj_s >= 0)
    ax.plot(t_traj_s[ok][::25], T_meas_C[ok][::25], ".", ms=1.5, color="0.5", label="RTD reading")
    for seg, planned, (lo, hi) in zip(result.segments, plan, result.windows, strict=True):
        t = np.linspace(lo, hi, 400)
        on, off = planned.t_on_s, planned.t_off_s
        curve = _response(t, on, off, seg.ambient_C, seg.rise_C, seg.a2_per_s, seg.lag_s)
        ax.plot(t, curve, lw=1)
    ax.set(xlabel="time, s", ylabel="temperature, °C", title="Fig. 9: open-loop segments and their fits")
    ax.legend(loc="upper left")
    fig.tight_layout()
    fig.savefig(folder / "fig9.png", dpi=110)
    names.append("fig9.png")

    x = np.array(fit.x_A2)
    fig = Figure(figsize=(6, 4.5))
    ax = fig.subplots()
    ax.errorbar(x, fit.rise_C, yerr=2 * np.array(fit.rise_sd_C), fmt="o", label="steady rise (±2 sd)")
    xs = np.linspace(0.0, max(x.max(), 0.1) * 1.1, 200)
    ax.plot(xs, thermal.steady_rise(xs, fitted), label="fitted Eqs. 11/12")
    ax.plot(xs, thermal.steady_rise(xs, prior), "--", label="before (the rig file's)")
    ax.set(xlabel="x = duty · I², A²", ylabel="ΔT_ss, °C", title="Fig. 11: steady rise against power")
    ax.legend()
    fig.tight_layout()
    fig.savefig(folder / "fig11.png", dpi=110)
    names.append("fig11.png")

    fig = Figure(figsize=(10, 4.5))
    a, b = fig.subplots(1, 2)
    a.errorbar(x, fit.a1_points, yerr=2 * np.array(fit.a1_points_sd), fmt="o", label="a1 = a2 ΔT / (R x)")
    a.plot(xs, fit.a1(xs), label=f"fitted ({fit.a1.form})")
    a.plot(xs, thermal.a1(xs, prior), "--", label="before")
    a.set(xlabel="x, A²", ylabel="a1, °C/J", title="Fig. 12: a1(x), Eq. 12")
    a.legend()
    rise = np.array(fit.rise_C)
    b.plot(rise, x, "o", label="data")
    rs = np.linspace(0, rise.max() * 1.1, 50)
    b.plot(rs, fit.eq13_slope_A2_per_C * rs + fit.eq13_intercept_A2, label="fitted Eq. 13 line")
    b.plot(rs, 0.05515 * rs - 0.16978, "--", label="paper's Eq. 13")
    if ff_line is not None:
        b.plot(rs, ff_line[0] * rs + ff_line[1], ":", lw=2, label="feed-forward used (chord)")
    b.set(xlabel="ΔT = T_d − T_amb, °C", ylabel="(Δt_h / P) I², A²", title="Eq. 13 feed-forward")
    b.legend()
    fig.tight_layout()
    fig.savefig(folder / "fig12.png", dpi=110)
    names.append("fig12.png")
    return names


def constitutive_figure(
    folder: Path, comparison: LawComparison, T_C: Array, strain: Array, sigma_MPa: float
) -> list[str]:
    """fig7.png: measured strain against temperature, with the Tanaka and Liang-Rogers fits."""
    fig = Figure(figsize=(6, 4.5))
    ax = fig.subplots()
    ax.plot(T_C[::5], strain[::5], ".", ms=2, color="0.5", label="encoder (lag-corrected T)")
    Ts = np.linspace(float(np.min(T_C)), float(np.max(T_C)), 300)
    for fit, style in ((comparison.tanaka, "-"), (comparison.liang_rogers, "--")):
        label = f"{fit.law} (RMS {fit.residual_rms:.2g})"
        ax.plot(Ts, constitutive.strain(Ts, sigma_MPa, fit.wire), style, label=label)
    ax.set(xlabel="temperature, °C", ylabel="strain", title=f"Fig. 7: {comparison.better} fits better")
    ax.legend()
    fig.tight_layout()
    fig.savefig(folder / "fig7.png", dpi=110)
    return ["fig7.png"]
