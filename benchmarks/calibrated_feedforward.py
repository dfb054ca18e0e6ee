"""Tracking with the default vs a recalibrated thermal model, when the rig is not the paper's.

    python -m benchmarks.calibrated_feedforward [--seeds 3] [--hold-s 60]

For each simulated rig (the paper's, a room at 30 °C, heat loss a2 = 0.06 1/s, both),
the thermal model is identified from the rig's own open-loop segments (the default
plan of smalab.backend.calibration.thermal_fit, hold --hold-s, cool 15 s, P = 200 ms; planned
with the *default* model, as an operator who does not yet know the rig would). Then
each controller tracks the paper's step sequence and 6th-order polynomial (--preheat)
twice on the same rig and seed: with the default model (PlantKnowledge(): ambient
22 °C, a2 0.047, Eq. 12 and Eq. 13 of the paper) and with the calibrated one (fitted
ambient, a2, Eq. 12 coefficients and RTD lag, and the Eq. 13 line the instrument
uses: smalab.backend.calibration.experiment.feedforward_line, the chord of the fitted
x(dT + 2 °C) over the operating range). The column "Eq. 13 in range" is the
alternative tried and not taken: a least-squares line through the segments in the
operating range only. Identification seeds
(100 + ...) differ from the tracking seeds (0, 1, ...).

Printed: the mean (and range) over seeds of the paper's RMS temperature error
(steady state for the steps, tracking for the polynomial), default vs calibrated,
and their ratio calibrated / default (< 1: the calibration helps).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from benchmarks.machine import describe
from smalab.backend.calibration import thermal_fit as tf
from smalab.backend.calibration import thermal_plan as tp
from smalab.backend.calibration.experiment import feedforward_line, operating_range
from smalab.backend.control.controllers import ControllerName, PlantKnowledge
from smalab.backend.control.feedforward import Eq13
from smalab.backend.headless import RunResult, RunSetup, run
from smalab.backend.sim_identification import fit_plan_on_sim
from smalab.backend.trajectories import Sampled, Trajectory, parse_json, sample
from smalab.sim.params import RigParams, ThermalParams, WireParams

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
PERIOD_MS = 200.0
# (label, file, preheat): the paper's steps and 6th-order polynomial (benchmarks/paper_figures.py)
TRAJECTORIES = (("steps", "steps_paper.json", False), ("poly6", "poly6_heating.json", True))
RIGS: tuple[tuple[str, RigParams], ...] = (
    ("paper rig", RigParams()),
    ("ambient 30 °C", RigParams(ambient_C=30.0)),
    ("a2 0.06 1/s", RigParams(thermal=ThermalParams(a2_per_s=0.06))),
    ("30 °C and a2 0.06", RigParams(ambient_C=30.0, thermal=ThermalParams(a2_per_s=0.06))),
)
DEFAULT = PlantKnowledge()  # what the controller assumes without calibration


def trajectory(file: str) -> Trajectory:
    return parse_json(json.loads((EXAMPLES / file).read_text()))


def identify(rig: RigParams, seed: int, hold_s: float = 60.0, cool_s: float = 15.0) -> tf.ThermalFit:
    """The thermal model from the rig's own open-loop segments (planned with the default model).

    The plan keeps the default model's prediction at <= 75 °C from a 22 °C room, so a
    warmer room or a lower heat loss does not push the wire much past 80 °C.
    """
    plan = tp.default_plan(
        rig.current_A, PERIOD_MS, tick_ms=rig.tick_s * 1e3, ambient_C=DEFAULT.ambient_C, max_temp_C=75.0
    )
    segs = fit_plan_on_sim(rig, plan, 100 * seed, period_ms=PERIOD_MS, hold_s=hold_s, cool_s=cool_s)
    # R is the rig's nameplate value (it only scales a1; Eqs. 11/12 use the product a1 R).
    return tf.fit_thermal(segs, DEFAULT.thermal.R_ohm, rig.current_A, configured_ambient_C=DEFAULT.ambient_C)


def calibrated(fit: tf.ThermalFit, rig: RigParams) -> PlantKnowledge:
    """What the controller knows after calibration: fitted room, Eqs. 11/12/13 and RTD lag."""
    params = tf.to_thermal_params(fit, DEFAULT.thermal)
    return PlantKnowledge(
        ambient_C=fit.ambient_C,
        current_A=rig.current_A,
        period_ms=PERIOD_MS,
        sensor_lag_s=fit.lag_s,
        thermal=params,
        eq13=Eq13(
            *feedforward_line(params, fit.ambient_C, rig.current_A, *operating_range(WireParams(), 90.0))
        ),
    )


OPERATING_C = (35.0, 62.0)  # the trajectories' span (steps 35-60 °C, polynomial 38-62 °C)


def eq13_over(fit: tf.ThermalFit, lo_C: float, hi_C: float, margin_C: float = 5.0) -> Eq13:
    """The Eq. 13 line fitted only to the segments whose rise lies in the operating range (+- margin).

    The paper fitted its line over the range it used (Fig. 12); a line over the whole plan
    (rises 3-53 °C) bends towards the small-x points, where a1(x) is steep. Falls back to
    `to_eq13` with fewer than 3 segments in range.
    """
    rise = np.array(fit.rise_C)
    keep = (rise >= lo_C - fit.ambient_C - margin_C) & (rise <= hi_C - fit.ambient_C + margin_C)
    if int(keep.sum()) < 3:
        return tf.to_eq13(fit)
    m, _, b, _, _ = tf.fit_eq13(rise[keep], np.array(fit.rise_sd_C)[keep], np.array(fit.x_A2)[keep])
    return Eq13(slope_A2_per_C=m, intercept_A2=b)


@dataclass(frozen=True)
class Outcome:
    """One run's figures (°C). NaN where there is none (see `note`)."""

    paper_C: float  # the paper's figure (backend.metrics): from the first reach on
    window_C: float  # RMS over a fixed window, the same for every run (see `window_rms`)
    reached: str  # steps reached "k/n", or "" for the polynomial
    note: str  # "" or why a figure is missing


def window_rms(result: RunResult, ref: Sampled) -> float:
    """RMS of T_meas - T_ref over a window that does not depend on the run.

    The paper's figure counts only from the moment each setpoint is first reached, so a
    controller that creeps up to a setpoint is scored on less (and the easier) data than
    one that overshoots. This one is fixed: for steps, the second half of every step
    (the settled part, 25 s of each 50 s); for other kinds, the whole trajectory.
    """
    tab = result.table
    t = tab.t_traj_s
    on = (t >= -1e-9) & (t < ref.duration_s - 1e-9)
    if ref.kind == "steps":
        starts = np.asarray(ref.t_s, dtype=np.float64)
        ends = np.append(starts[1:], ref.duration_s)
        on &= np.any([(t >= a + (b - a) / 2) & (t < b) for a, b in zip(starts, ends, strict=True)], axis=0)
    err = tab.T_meas_C[on, 0] - tab.T_ref_C[on, 0]
    return float(np.sqrt(np.mean(err * err)))


def outcome(
    rig: RigParams,
    controller: ControllerName,
    traj: Trajectory,
    preheat: bool,
    plant: PlantKnowledge | None,
    seed: int,
) -> Outcome:
    setup = RunSetup(rig=rig, controller=controller, seed=seed, preheat=preheat, plant=plant)
    ref = sample(traj, setup.limits())
    try:
        res = run([ref], setup)
    except ValueError as exc:  # the preheat never reached the first value
        return Outcome(math.nan, math.nan, "", f"no run: {exc}")
    m = res.metrics[0]
    paper = math.nan if m.rms_temperature_error_C is None else m.rms_temperature_error_C
    reached = "" if m.steps_total is None else f"{m.steps_reached}/{m.steps_total}"
    note = ""
    if not math.isfinite(paper):
        note = "never reached" if m.kind == "steps" else "above the reference after the preheat"
    return Outcome(paper, window_rms(res, ref), reached, note)


@dataclass(frozen=True)
class Row:
    rig: str
    controller: str
    trajectory: str
    default: list[Outcome]
    calibrated: list[Outcome]
    ranged: list[Outcome]  # calibrated, Eq. 13 over the operating range (paper controller only)
    truth: list[Outcome]  # the controller knows the rig's truth (plant=None)

    def cells(self) -> str:
        def fig(xs: list[Outcome], key: str) -> list[float]:
            return [float(getattr(o, key)) for o in xs]

        def mean(v: list[float]) -> str:
            ok = [x for x in v if math.isfinite(x)]
            miss = len(v) - len(ok)
            if not ok:
                return "n/a"
            return f"{statistics.mean(ok):.4f}" + (f" ({miss} n/a)" if miss else "")

        def ratio(key: str, xs: list[Outcome] | None = None, short: bool = False) -> str:
            num = fig(self.calibrated if xs is None else xs, key)
            r = [c / d for c, d in zip(num, fig(self.default, key), strict=True)]
            ok = [x for x in r if math.isfinite(x)]
            if not ok:
                return "n/a"
            if short:
                return f"{statistics.mean(ok):.2f}"
            return f"{statistics.mean(ok):.2f} ({min(ok):.2f}-{max(ok):.2f})"

        def reached(xs: list[Outcome]) -> str:
            return ",".join(o.reached for o in xs) if xs[0].reached else "-"

        notes = sorted({o.note for o in self.default + self.calibrated + self.ranged if o.note})
        ranged = (
            f"{mean(fig(self.ranged, 'window_C'))} ({ratio('window_C', self.ranged, True)})"
            if self.ranged
            else "="
        )
        return (
            f"| {self.rig} | {self.controller} | {self.trajectory} "
            f"| {mean(fig(self.default, 'paper_C'))} | {mean(fig(self.calibrated, 'paper_C'))} "
            f"| {ratio('paper_C')} | {reached(self.default)} | {reached(self.calibrated)} "
            f"| {mean(fig(self.default, 'window_C'))} | {mean(fig(self.calibrated, 'window_C'))} "
            f"| {ratio('window_C')} | {ranged} | {mean(fig(self.truth, 'window_C'))} | {'; '.join(notes)} |"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--hold-s", type=float, default=60.0)
    args = parser.parse_args()
    print(f"machine: {describe()}")
    t0 = time.perf_counter()
    trajs = [(label, trajectory(file), preheat) for label, file, preheat in TRAJECTORIES]
    rows: list[Row] = []
    fits: list[str] = []
    for rig_label, rig in RIGS:
        plants, ranged = [], []
        for seed in range(args.seeds):
            fit = identify(rig, seed + 1, args.hold_s)
            plants.append(calibrated(fit, rig))
            ranged.append(replace(plants[-1], eq13=eq13_over(fit, *OPERATING_C)))
            fits.append(
                f"| {rig_label} | {seed + 1} | {rig.ambient_C:g} | {fit.ambient_C:.3f} | "
                f"{rig.thermal.a2_per_s:g} | {fit.a2_per_s:.5f} | {fit.lag_s:.3f} | {fit.a1.form} | "
                f"{fit.eq13_slope_A2_per_C:.5f} | {fit.eq13_intercept_A2:+.5f} | "
                f"{ranged[-1].eq13.slope_A2_per_C:.5f} | {ranged[-1].eq13.intercept_A2:+.5f} |"
            )
        for controller in ("paper", "model"):
            for label, traj, preheat in trajs:
                d = [outcome(rig, controller, traj, preheat, DEFAULT, s) for s in range(args.seeds)]
                c = [outcome(rig, controller, traj, preheat, plants[s], s) for s in range(args.seeds)]
                r = (
                    [outcome(rig, controller, traj, preheat, ranged[s], s) for s in range(args.seeds)]
                    if controller == "paper"
                    else []
                )
                t = [outcome(rig, controller, traj, preheat, None, s) for s in range(args.seeds)]
                rows.append(Row(rig_label, controller, label, d, c, r, t))
    print(
        f"\nThermal calibration (hold {args.hold_s:g} s; default model: ambient 22, a2 0.047, Eq. 13 paper)\n"
    )
    print(
        "| rig | id seed | ambient true | ambient fit | a2 true | a2 fit | lag fit s | a1 form | "
        "Eq.13 slope | Eq.13 intercept | Eq.13 in-range slope | in-range intercept |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    print("\n".join(fits))
    print(
        f"\nRMS temperature error, °C: mean over {args.seeds} tracking seeds (n/a: no figure, see notes); "
        "ratio: mean (range) of the per-seed ratios. 'paper fig.': smalab.backend.metrics "
        "(steps: steady state "
        "from each first reach; polynomial: tracking from the first reach); 'window': fixed window "
        "(steps: second half of each step; polynomial: all of it)\n"
    )
    print(
        "| rig | controller | trajectory | paper fig. default | paper fig. calibrated | ratio cal/def "
        "| steps reached default | steps reached cal. | window default | window calibrated "
        "| ratio cal/def | window cal., Eq. 13 in range (ratio) "
        "| window, true ambient and a2 (paper: Eq. 13 of the paper) | notes |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    print("\n".join(r.cells() for r in rows))
    print(f"\nwall time {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
