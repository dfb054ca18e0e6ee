"""A run's standard figures: temperature with its reference, pulse width, strain (model and
encoder), stress (± 1 sd), the events marked, on one time axis.

matplotlib's object API (`matplotlib.figure.Figure`, no pyplot): no global figure state,
so a server thread may draw. SVG, PDF or PNG, chosen by the file's suffix.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import xarray as xr
from matplotlib.figure import Figure

FORMATS = ("svg", "pdf", "png")
MARKED = ("run_started", "preheat_done", "run_ended", "tripped", "reset_done", "gains_applied")
MAX_POINTS = 20_000  # per line: a long run is thinned for drawing (every k-th tick)


def run_figure(ds: xr.Dataset) -> Figure:
    """The four stacked panels of one run (every wire), events as vertical lines."""
    fig = Figure(figsize=(9, 9), layout="constrained")
    axes = fig.subplots(4, 1, sharex=True)
    t = ds["time"].values
    step = max(1, len(t) // MAX_POINTS)
    ts = t[::step]
    wires = range(ds.sizes["wire"])
    colours = [f"C{w}" for w in wires]
    temp, width, strain, stress = axes
    for w, c in zip(wires, colours, strict=True):
        tag = f" {w}" if ds.sizes["wire"] > 1 else ""
        temp.plot(ts, ds["T_meas_C"].values[::step, w], color=c, lw=1, label=f"measured{tag}")
        temp.plot(ts, ds["T_ref_C"].values[::step, w], color=c, lw=1, ls="--", label=f"reference{tag}")
        width.plot(ts, ds["width_ms"].values[::step, w], color=c, lw=0.8, label=f"wire{tag or ' 0'}")
        if "strain_model" in ds:
            strain.plot(ts, ds["strain_model"].values[::step, w], color=c, lw=1, label=f"model{tag}")
        if "strain_measured" in ds:
            strain.plot(ts, ds["strain_measured"].values[::step, w], color=c, lw=1, ls=":",
                        label=f"encoder{tag}")  # fmt: skip
        if "stress_MPa" in ds:
            s = ds["stress_MPa"].values[::step, w]
            stress.plot(ts, s, color=c, lw=1, label=f"stress{tag}")
            if "stress_sd_MPa" in ds:
                sd = ds["stress_sd_MPa"].values[::step, w]
                stress.fill_between(ts, s - sd, s + sd, color=c, alpha=0.25, lw=0, label=f"± 1 sd{tag}")
    if "strain_model" not in ds and "strain_measured" not in ds:
        strain.text(0.5, 0.5, "no strain columns in this file", transform=strain.transAxes, ha="center")
    if "stress_MPa" not in ds:
        stress.text(0.5, 0.5, "no stress column in this file", transform=stress.transAxes, ha="center")
    temp.set_ylabel("temperature, °C")
    width.set_ylabel("pulse width, ms")
    strain.set_ylabel("strain")
    stress.set_ylabel("stress, MPa")
    stress.set_xlabel("run time, s")
    _mark_events(ds, axes)
    for ax in axes:
        ax.grid(True, lw=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="upper right", fontsize="small")
    fig.suptitle(_title(ds))
    return fig


def _mark_events(ds: xr.Dataset, axes: np.ndarray) -> None:
    if "event_time" not in ds.coords:
        return
    top = axes[0]
    for when, kind in zip(ds["event_time"].values, ds["event_kind"].values, strict=True):
        if str(kind) not in MARKED or not np.isfinite(when):
            continue
        colour = "red" if kind == "tripped" else "0.4"
        for ax in axes:
            ax.axvline(float(when), color=colour, lw=0.7, ls="-.")
        top.annotate(str(kind).replace("_", " "), (float(when), 1.0), xycoords=("data", "axes fraction"),
                     rotation=90, va="top", ha="right", fontsize="x-small", color=colour)  # fmt: skip


def _title(ds: xr.Dataset) -> str:
    a = ds.attrs
    parts = [f"run {a.get('run_id', '?')}", str(a.get("state", ""))]
    try:
        meta = json.loads(a.get("metadata", "{}"))
    except (TypeError, json.JSONDecodeError):
        meta = {}
    if isinstance(meta, dict) and meta.get("sample"):
        parts.append(f"sample {meta['sample']}")
    if a.get("start_time"):
        parts.append(str(a["start_time"]))
    return " · ".join(p for p in parts if p)


def save(fig: Figure, out: Path) -> None:
    """The figure to `out`, its format from the suffix (svg, pdf, png). Raises ValueError."""
    fmt = out.suffix.lower().lstrip(".")
    if fmt not in FORMATS:
        raise ValueError(f"{out}: give a .svg, .pdf or .png file")
    fig.savefig(out, format=fmt, dpi=150)
