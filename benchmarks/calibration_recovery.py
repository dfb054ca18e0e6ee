"""Recovery of known parameters by the calibration fits on the simulated rig, over seeds.

    python -m benchmarks.calibration_recovery [--seeds 10] [--hold-s 120]

For each parameter: the truth, the mean error (bias), the max |error|, the mean stated
sd and the fraction of seeds with |error| < 2 sd (0.95 if the sds are honest).
Thermal: the default plan (11 segments, hold --hold-s, cool 40 s, P = 200 ms), paper
parameters and a changed plant (ambient 30 °C, a2 0.06 1/s, other a1 coefficients).
Constitutive: a 0.25 °C/s heating ramp with lag compensation; one load (Tanaka and
Liang-Rogers truth, A_s/A_f shifted +5 °C) and three loads 0/60/120 MPa (C_A, E_A,
E_M free). Force: sigma = 50 MPa constant, per-200-ms-period means in the transformation.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np

from benchmarks.machine import describe
from smalab.backend.calibration import constitutive_fit as cf
from smalab.backend.calibration import force
from smalab.backend.calibration import thermal_fit as tf
from smalab.backend.calibration import thermal_plan as tp
from smalab.backend.sim_identification import fit_plan_on_sim
from smalab.sim import thermal as sim_thermal
from smalab.sim.params import LoadParams, RigParams, ThermalParams, WireParams

Rows = dict[str, list[tuple[float, float]]]  # name -> [(error, sd)] per seed


def thermal_rows(rig: RigParams, seeds: int, hold_s: float) -> tuple[Rows, dict[str, float]]:
    th = rig.thermal
    truth = {
        "a2_per_s": th.a2_per_s,
        "lag_s": rig.rtd.lag_s,
        "ambient_C": rig.ambient_C,
        "a1_c1": th.a1_c1,
        "a1_k1_per_A2": th.a1_k1_per_A2,
        "a1_c2": th.a1_c2,
        "a1_k2_per_A2": th.a1_k2_per_A2,
        "rise_C@x=1.2": float(sim_thermal.steady_rise(1.2, th)),
    }
    rows: Rows = {k: [] for k in truth}
    plan = tp.default_plan(rig.current_A, 200.0, ambient_C=rig.ambient_C, prior=th)
    for seed in range(seeds):
        segs = fit_plan_on_sim(rig, plan, 1000 * seed, idle_s=5.0, hold_s=hold_s, cool_s=40.0)
        fit = tf.fit_thermal(segs, th.R_ohm, rig.current_A)
        a1 = fit.a1
        got = {
            "a2_per_s": (fit.a2_per_s, fit.a2_sd_per_s),
            "lag_s": (fit.lag_s, fit.lag_sd_s),
            "ambient_C": (fit.ambient_C, fit.ambient_sd_C),
            "a1_c1": (a1.c1, a1.c1_sd),
            "a1_k1_per_A2": (a1.k1_per_A2, a1.k1_sd_per_A2),
            "a1_c2": (a1.c2, a1.c2_sd),
            "a1_k2_per_A2": (a1.k2_per_A2, a1.k2_sd_per_A2),
        }
        j = int(np.argmin(np.abs(np.array(fit.x_A2) - 1.2)))
        got["rise_C@x=1.2"] = (fit.rise_C[j], fit.rise_sd_C[j])
        for k, (v, sd) in got.items():
            rows[k].append((v - truth[k], sd))
    return rows, truth


SWITCH = cf.heating_ramp_switch(22.0, 85.0, 0.25, 2.0, 200.0, 0.002, ThermalParams())


def heating(rig: RigParams, truth: WireParams, sigma: float, seed: int) -> cf.HeatingData:
    r = replace(rig, true_wire=truth, load=LoadParams(sigma_MPa=sigma))
    t, T, eps = cf.run_heating_on_sim(SWITCH, r, seed)
    return cf.HeatingData(cf.correct_lag(t, T, r.rtd.lag_s), eps, r.load)


def constitutive_rows(truth: WireParams, loads: tuple[float, ...], seeds: int) -> tuple[Rows, int]:
    rows: Rows = {}
    right_law = 0
    for seed in range(seeds):
        data = [heating(RigParams(), truth, s, 10 * seed + i) for i, s in enumerate(loads)]
        if len(loads) == 1:
            cmp = cf.compare_laws(data)
            right_law += cmp.better == truth.law
            fit = cmp.tanaka if truth.law == "tanaka" else cmp.liang_rogers
        else:
            fit = cf.fit_constitutive(data, truth.law)
            right_law += 1
        for name, p in fit.params.items():
            if p.fitted:
                rows.setdefault(name, []).append((p.value - float(getattr(truth, name)), p.sd))
    return rows, right_law


def force_rows(seeds: int) -> Rows:
    rig = replace(RigParams(), load=LoadParams(sigma_MPa=50.0))
    rows: Rows = {"sigma_MPa (per period)": [], "sigma_MPa (run mean)": []}
    for seed in range(seeds):
        t, T, eps = cf.run_heating_on_sim(SWITCH, rig, 500 + seed)
        Tc = cf.correct_lag(t, T, rig.rtd.lag_s)
        est = force.sense_stress(
            force.period_means(eps, 10), force.period_means(Tc, 10), rig.true_wire, strain_sd=1e-5
        )
        m = est.sensed
        err = est.sigma_MPa[m] - 50.0
        rows["sigma_MPa (per period)"] += list(zip(err, est.sigma_sd_MPa[m], strict=True))
        rows["sigma_MPa (run mean)"].append(
            (float(np.mean(err)), float(np.sqrt(np.mean(est.sigma_sd_MPa[m] ** 2) / m.sum())))
        )
    return rows


def table(title: str, rows: Rows, truth: dict[str, float] | None = None) -> None:
    print(f"\n{title}")
    print(
        f"  {'parameter':24s} {'truth':>10s} {'mean err':>11s} {'max |err|':>11s} "
        f"{'mean sd':>11s} {'<2sd':>6s}"
    )
    for name, vals in rows.items():
        e = np.array([v[0] for v in vals])
        s = np.array([v[1] for v in vals])
        tr = f"{truth[name]:10.5g}" if truth and name in truth else f"{'':10s}"
        print(
            f"  {name:24s} {tr} {np.mean(e):11.3e} {np.max(np.abs(e)):11.3e} {np.mean(s):11.3e} "
            f"{np.mean(np.abs(e) < 2 * s):6.2f}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--hold-s", type=float, default=120.0)
    args = parser.parse_args()
    print(f"machine: {describe()}")
    t0 = time.perf_counter()
    changed = replace(
        RigParams(),
        ambient_C=30.0,
        thermal=ThermalParams(a2_per_s=0.06, a1_c1=6.0, a1_k1_per_A2=3.0, a1_c2=4.0, a1_k2_per_A2=0.2),
    )
    for label, rig in (("paper plant", RigParams()), ("changed plant", changed)):
        rows, truth = thermal_rows(rig, args.seeds, args.hold_s)
        table(f"thermal, {label} ({args.seeds} seeds, hold {args.hold_s:g} s)", rows, truth)
    cases = (
        ("Tanaka, paper wire, 0 MPa", WireParams(), (0.0,)),
        ("Tanaka, shifted +5 °C, 50 MPa", WireParams().shifted(5.0), (50.0,)),
        ("Liang-Rogers truth, 0 MPa", WireParams(law="liang_rogers"), (0.0,)),
        ("Tanaka, C_A 20, loads 0/60/120 MPa", replace(WireParams(), C_A_MPa_per_C=20.0), (0.0, 60.0, 120.0)),
    )
    for label, truth_w, loads in cases:
        rows_c, right = constitutive_rows(truth_w, loads, args.seeds)
        tr = {k: float(getattr(truth_w, k)) for k in rows_c}
        table(f"constitutive, {label}: right law chosen {right}/{args.seeds}", rows_c, tr)
    table(f"force sensing, constant 50 MPa ({args.seeds} seeds)", force_rows(args.seeds), None)
    print(f"\nwall time {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
