"""The paper's figures on the simulated rig, and the rig's own checks (the design brief's).

    python -m benchmarks.paper_figures [--seeds 5] [--period-ms P] [--rig RIG.toml [--calibrate]]
        [--controllers paper,model,planned] [--sample-s S]
    python -m benchmarks.paper_figures --plots DIR [--tuned PRESET.json]

Prints, for the paper's controller and the `model` controller, the RMS
temperature error for the step sequence and the 6th/7th-order polynomials
(mean and range over seeds), the RMS strain error (model vs encoder), and
the thermal plant's open-loop checks: steady state vs Eqs. 11/12, the same
duty at periods 50-500 ms, and the rise at t = 1/a2.

--period-ms runs the controllers at another PWM period (a rig file's
period_ms, 20-1000 ms; default 200). --rig runs the figures on a simulated rig
file (its truth, and what its controllers are told); --calibrate first
identifies the rig's thermal model from its own open-loop segments, as
benchmarks.calibrated_feedforward does, and the controllers use that.
--sample-s samples the two polynomials every S seconds instead of the paper's
2 s (the figure is against that staircase: what its jumps cost through the
RTD's lag; the steps are unchanged).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
from dataclasses import replace
from pathlib import Path

import numpy as np

from benchmarks.machine import describe
from smalab.backend.control.controllers import CONTROLLERS
from smalab.backend.headless import RunSetup, run
from smalab.backend.trajectories import parse_json, sample
from smalab.sim import thermal
from smalab.sim.params import RigParams, ThermalParams
from smalab.sim.rig import SimRig

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
CASES = (
    ("steps_paper.json", "steps", 0.0551, 3.4479e-4, False),
    ("poly6_heating.json", "6th-order polynomial", 0.1472, None, True),
    ("poly7_heating.json", "7th-order polynomial", 0.1262, 2.3455e-4, True),
)


def open_loop(x: float, period_ms: int, seconds: float, th: ThermalParams) -> tuple[np.ndarray, float]:
    """T_true per tick under open-loop PWM, and the x that whole ticks give."""
    sim = SimRig(RigParams(thermal=th), seed=0)
    per = period_ms // 2
    on = round(x / 4 * per)
    sw = np.zeros((per, 1), dtype=bool)
    sw[:on] = True
    n = math.ceil(seconds * 1000 / period_ms)
    return np.concatenate([sim.step(sw).T_true_C[:, 0] for _ in range(n)]), on / per * 4


def plant_checks() -> None:
    th = ThermalParams()
    print("thermal plant, open loop (x = duty * I^2):")
    worst = 0.0
    for x in (0.25, 0.5, 1.0, 2.0, 3.0, 4.0):
        T, x_on = open_loop(x, 200, 300, th)
        err = (float(np.mean(T[-5000:])) - 22.0) / float(thermal.steady_rise(x_on, th)) - 1
        worst = max(worst, abs(err))
    print(f"  steady state vs Eqs. 11/12, x in [0.25, 4] A^2: worst {100 * worst:.3f} % (limit 5 %)")
    for win in (th.power_window_s, 0.1):
        th_w = replace(th, power_window_s=win)
        errs = []
        for period in (50, 100, 200, 250, 500):
            T, _ = open_loop(1.6, period, 300, th_w)
            errs.append((float(np.mean(T[-5000:])) - 22.0) / float(thermal.steady_rise(1.6, th_w)) - 1)
        print(
            f"  same duty (40 %) at P = 50..500 ms, power averaged over {win:g} s: "
            + ", ".join(f"{100 * e:+.2f} %" for e in errs)
        )
    ratios = []
    for x in (0.5, 1.0, 2.0, 3.0):
        T, _ = open_loop(x, 200, 400, th)
        tau = round((1 / th.a2_per_s) / 0.002)
        ratios.append((float(np.mean(T[tau - 50 : tau + 50])) - 22) / (float(np.mean(T[-5000:])) - 22))
    print(
        "  rise at t = 1/a2 over final rise, x = 0.5, 1, 2, 3 A^2: "
        + ", ".join(f"{r:.3f}" for r in ratios)
        + f" (first order: {1 - math.exp(-1):.3f}, within 10 %)"
    )


def figures(
    seeds: int,
    base: RunSetup | None = None,
    controllers: tuple[str, ...] = ("paper", "model"),
    sample_s: float | None = None,
) -> None:
    """The paper's figures over seeds; base: the rig, period and plant knowledge (default: the paper's);
    sample_s: the polynomials sampled this often (s) instead of their files' (the paper's 2 s)."""
    base = base or RunSetup()
    for name, label, paper_T, paper_eps, preheat in CASES:
        spec = json.loads((EXAMPLES / name).read_text())
        if sample_s is not None and spec["kind"] == "polynomial":
            spec["sample_s"] = sample_s
        traj = parse_json(spec)
        sampled = f", sampled every {spec['sample_s']:g} s" if "sample_s" in spec else ""
        print(f"{label} ({name}{', --preheat' if preheat else ''}{sampled}); paper: {paper_T} °C", end="")
        print(f", strain {paper_eps:.3g}" if paper_eps else "")
        for controller in controllers:
            T_err, eps_err = [], []
            for seed in range(seeds):
                setup = replace(base, controller=controller, seed=seed, preheat=preheat)  # type: ignore[arg-type]
                m = run([sample(traj, setup.limits())], setup).metrics[0]
                assert m.rms_temperature_error_C is not None and m.rms_strain_error is not None
                T_err.append(m.rms_temperature_error_C)
                eps_err.append(m.rms_strain_error)
            print(
                f"  {controller:7s} RMS T error {statistics.mean(T_err):.4f} °C "
                f"({min(T_err):.4f}-{max(T_err):.4f}, {statistics.mean(T_err) / paper_T:.2f}x paper); "
                f"RMS strain error {statistics.mean(eps_err):.3g}"
            )


def stretched_and_mismatched() -> None:
    """The 6th-order shape over longer durations, and a wire 0.5 °C off the model."""
    base = json.loads((EXAMPLES / "poly6_heating.json").read_text())
    for k in (2, 4):
        data = dict(base, duration_s=base["duration_s"] * k)
        data["coefficients"] = [c / k**i for i, c in enumerate(base["coefficients"])]
        out = []
        for controller in ("paper", "model"):
            setup = RunSetup(controller=controller, preheat=True)  # type: ignore[arg-type]
            m = run([sample(parse_json(data), setup.limits())], setup).metrics[0]
            out.append(f"{controller} {m.rms_temperature_error_C:.4f} °C")
        print(f"6th-order shape over {data['duration_s']:g} s (seed 0, --preheat): " + ", ".join(out))
    for name in ("steps_paper.json", "poly7_heating.json"):
        rig = RigParams()
        setup = RunSetup(
            rig=replace(rig, true_wire=rig.true_wire.shifted(0.5)), preheat=name != "steps_paper.json"
        )
        m = run(
            [sample(parse_json(json.loads((EXAMPLES / name).read_text())), setup.limits())], setup
        ).metrics[0]
        print(f"{name}, true wire 0.5 °C above the model (seed 0): RMS strain error {m.rms_strain_error:.3g}")


def plots(folder: Path, tuned: Path | None, seed: int = 0, model_period_ms: float = 200.0) -> list[Path]:
    """The paper's figures regenerated (seed 0): per trajectory, the temperature against the
    reference and the strain (model vs encoder), for the paper's controller, the tuned paper
    controller (a `smalab tune --save` preset, if given), both at the paper's 200 ms period,
    and the `model` controller at model_period_ms (the best: 20 ms, docs/tuning.md); the
    paper's RMS figure and ours in each title. matplotlib's object API, no pyplot."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from smalab.backend.control.paper import PaperGains

    folder.mkdir(parents=True, exist_ok=True)
    runs: list[tuple[str, str, PaperGains | None, float]] = [("paper", "paper's controller", None, 200.0)]
    if tuned is not None:
        preset = json.loads(tuned.read_text())
        runs.append(("paper", "tuned paper controller", PaperGains(**preset["gains"]), 200.0))
    runs.append(("model", f"model controller ({model_period_ms:g} ms)", None, model_period_ms))
    written = []
    for name, _label, paper_T, paper_eps, preheat in CASES:
        traj = parse_json(json.loads((EXAMPLES / name).read_text()))
        results = []
        for controller, run_label, gains, period_ms in runs:
            setup = RunSetup(controller=controller, seed=seed, preheat=preheat, period_ms=period_ms)  # type: ignore[arg-type]
            res = run([sample(traj, setup.limits())], setup, paper_gains=gains)
            results.append((run_label, res))
        stem = name.removesuffix(".json")
        for quantity in ("temperature", "strain"):
            fig = Figure(figsize=(9.0, 4.8))
            FigureCanvasAgg(fig)
            ax = fig.add_subplot(1, 1, 1)
            parts = []
            for i, (run_label, res) in enumerate(results):
                t, m = res.table, res.metrics[0]
                on = t.t_traj_s >= 0
                x = t.t_traj_s[on]
                if quantity == "temperature":
                    if i == 0:
                        ax.plot(x, t.T_ref_C[on, 0], color="black", lw=1.0, label="reference")
                    ax.plot(x, t.T_meas_C[on, 0], lw=0.8, label=f"{run_label}, measured")
                    parts.append(f"{run_label} {m.rms_temperature_error_C:.4f} °C")
                else:
                    if i == 0:
                        ax.plot(
                            x,
                            t.strain_measured[on, 0],
                            color="black",
                            lw=1.0,
                            label="encoder (dashed: later runs')",
                        )
                    ax.plot(x, t.strain_model[on, 0], lw=0.8, label=f"{run_label}, model")
                    if i > 0:  # each run's own encoder, thin and dashed
                        ax.plot(x, t.strain_measured[on, 0], lw=0.5, ls="--", color=f"C{i}")
                    parts.append(f"{run_label} {m.rms_strain_error:.3g}")
            paper = (
                f"paper {paper_T} °C"
                if quantity == "temperature"
                else (f"paper {paper_eps:.3g}" if paper_eps else "paper: none")
            )
            ax.set_title(
                f"{traj.name or stem}: RMS {quantity} error, {paper}\nours (seed {seed}): "
                + ", ".join(parts),
                fontsize=8,
            )
            ax.set_xlabel("trajectory time, s")
            ax.set_ylabel("temperature, °C" if quantity == "temperature" else "strain (to recover)")
            ax.legend(fontsize=7)
            fig.tight_layout()
            path = folder / f"{stem}_{quantity}.png"
            fig.savefig(path, dpi=110)
            written.append(path)
    return written


def base_setup(period_ms: float, rig_file: Path | None, calibrate: bool) -> RunSetup:
    """The run setup the figures use: the paper's rig, or a simulated rig file's, at this period."""
    if rig_file is None:
        if calibrate:
            raise SystemExit("--calibrate needs --rig")
        return RunSetup(period_ms=period_ms)
    from smalab.backend.rigfile import load_rig_file

    spec = load_rig_file(rig_file)
    plant = replace(spec.plant, period_ms=period_ms)
    if calibrate:
        from benchmarks.calibrated_feedforward import calibrated, identify

        fit = identify(spec.rig, seed=1)
        plant = replace(calibrated(fit, spec.rig), period_ms=period_ms)
        print(
            f"calibrated on the rig: ambient {fit.ambient_C:.2f} °C, a2 {fit.a2_per_s:.4f} 1/s, "
            f"lag {fit.lag_s:.3f} s"
        )
    return RunSetup(rig=spec.rig, model_wire=spec.model_wire, period_ms=period_ms, plant=plant)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--period-ms", type=float, default=200.0, help="PWM period, ms (20-1000)")
    parser.add_argument("--rig", type=Path, default=None, metavar="RIG.toml", help="a simulated rig file")
    parser.add_argument(
        "--calibrate", action="store_true", help="identify the rig's thermal model first (with --rig)"
    )
    parser.add_argument(
        "--controllers",
        default="paper,model",
        help="comma-separated, of paper, model, planned (default: paper,model; planned plans "
        "each run first, about 11 s of CPU for a 120 s polynomial at 20 ms)",
    )
    parser.add_argument(
        "--plots", type=Path, default=None, metavar="DIR", help="write the figures here (only)"
    )
    parser.add_argument(
        "--tuned", type=Path, default=None, metavar="PRESET.json", help="a tuned paper preset"
    )
    parser.add_argument(
        "--sample-s",
        type=float,
        default=None,
        metavar="S",
        help="sample the polynomials every S s instead of the paper's 2 s (0.02-2)",
    )
    args = parser.parse_args()
    if args.sample_s is not None and not 0.02 <= args.sample_s <= 2.0:
        raise SystemExit("--sample-s must be in [0.02, 2] s")
    if args.sample_s is not None and args.plots is not None:
        raise SystemExit("--sample-s is for the figures' table, not --plots (those keep the paper's 2 s)")
    if not 20.0 <= args.period_ms <= 1000.0:
        raise SystemExit("--period-ms must be in [20, 1000] ms, as in a rig file")
    if args.seeds < 1:
        raise SystemExit("--seeds must be at least 1")
    print(f"machine: {describe()}")
    if args.plots is not None:
        for path in plots(args.plots, args.tuned, model_period_ms=args.period_ms):
            print(f"wrote {path}")
        return
    base = base_setup(args.period_ms, args.rig, args.calibrate)
    rig_label = str(args.rig) if args.rig is not None else "the paper's (default)"
    print(f"period {base.period_ms:g} ms, rig {rig_label}{', calibrated' if args.calibrate else ''}")
    if args.rig is None and args.period_ms == 200.0:
        plant_checks()
    controllers = tuple(c.strip() for c in args.controllers.split(",") if c.strip())
    unknown = sorted(set(controllers) - set(CONTROLLERS))
    if unknown or not controllers:
        raise SystemExit(f"--controllers: choose from {', '.join(CONTROLLERS)} (got {args.controllers!r})")
    figures(args.seeds, base, controllers, args.sample_s)
    if args.rig is None and args.period_ms == 200.0 and args.sample_s is None:
        stretched_and_mismatched()


if __name__ == "__main__":
    main()
