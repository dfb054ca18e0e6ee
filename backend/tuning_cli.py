"""`smalab tune` and `smalab sweep`: the command lines of backend.tuning and backend.sweep.

    smalab tune TRAJ... [--controller paper|model] [--objective rms|rms+energy|max]
                [--budget N] [--robust K] [--holdout TRAJ...] [--seed N] [--rig FILE.toml]
                [--storage DIR] [--save PRESET.json] [--json] [--scheduler tcp://HOST:8786] [--threads N]
    smalab sweep STUDY.toml [-o OUT.csv|OUT.parquet] [--hdf5 OUT.h5] [--figure OUT.png]
                 [--scheduler tcp://HOST:8786] [--threads N]

Errors are ValueErrors; backend.cli prints them in one line and exits 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any


def add_parsers(sub: Any) -> None:
    tune = sub.add_parser("tune", help="search a controller's gains on the batch simulator")
    tune.add_argument("trajectories", nargs="+", type=Path, metavar="TRAJ", help="trajectories to tune on")
    tune.add_argument("--controller", choices=("paper", "model"), default="paper", help="default: paper")
    tune.add_argument("--objective", choices=("rms", "rms+energy", "max"), default="rms", help="default: rms")
    tune.add_argument("--budget", type=int, default=200, metavar="N", help="candidate gain sets (200)")
    tune.add_argument("--robust", type=int, default=1, metavar="K", help="plant draws per candidate (1)")
    tune.add_argument(
        "--holdout", nargs="+", type=Path, default=[], metavar="TRAJ", help="report-only trajectories"
    )
    tune.add_argument("--seed", type=int, default=0, help="search and noise seed (0)")
    tune.add_argument("--rig", type=Path, default=None, metavar="FILE.toml", help="a simulated rig file")
    tune.add_argument(
        "--storage",
        type=Path,
        default=None,
        metavar="DIR",
        help="use the rig's active calibration stored here",
    )
    tune.add_argument("--save", type=Path, default=None, metavar="PRESET.json", help="write the gains preset")
    tune.add_argument("--json", action="store_true", help="print the result as one JSON object")
    tune.add_argument("--scheduler", default=None, metavar="tcp://HOST:8786", help="a Dask scheduler")
    tune.add_argument("--threads", type=int, default=1, metavar="N", help="local threads (1)")

    sweep = sub.add_parser("sweep", help="run a parameter study on the batch simulator")
    sweep.add_argument("study", type=Path, metavar="STUDY.toml")
    sweep.add_argument("-o", "--output", type=Path, default=None, metavar="OUT.csv|OUT.parquet")
    sweep.add_argument(
        "--hdf5", type=Path, default=None, metavar="OUT.h5", help="per-tick tables (tables = true)"
    )
    sweep.add_argument("--figure", type=Path, default=None, metavar="OUT.png", help="the summary figure")
    sweep.add_argument("--scheduler", default=None, metavar="tcp://HOST:8786", help="a Dask scheduler")
    sweep.add_argument("--threads", type=int, default=1, metavar="N", help="local threads (1)")
    sweep.add_argument("--quiet", action="store_true", help="no progress bar")


def _setup_for(args: argparse.Namespace) -> tuple[Any, Any, int | None]:
    """(RunSetup, Uncertainty, calibration version) from --rig and --storage."""
    from smalab.backend.calibration.store import CalibrationStore, plant_with_thermal, slug
    from smalab.backend.control.controllers import PlantKnowledge
    from smalab.backend.headless import RunSetup
    from smalab.backend.rigfile import RigFileError, builtin_rig, load_rig_file
    from smalab.backend.tuning import Uncertainty

    try:
        spec = load_rig_file(args.rig) if args.rig is not None else builtin_rig("sim")
    except RigFileError as exc:
        raise ValueError(str(exc)) from None
    if spec.driver != "sim":
        raise ValueError(f"{args.rig}: tuning runs on a simulated rig; this one is {spec.driver}")
    plant: PlantKnowledge = spec.plant
    unc, version = Uncertainty(), None
    if args.storage is not None:
        store = CalibrationStore(args.storage / "calibrations" / slug(spec.name))
        version = store.active
        record = store.get(version) if version is not None else None
        th = (record or {}).get("thermal")
        if th is not None:
            plant = plant_with_thermal(plant, th)
            unc = Uncertainty.from_calibration(th, version)
        else:
            version = None
    setup = RunSetup(rig=spec.rig, model_wire=spec.model_wire, plant=plant, period_ms=plant.period_ms)
    return setup, unc, version


def _sampled(paths: list[Path], setup: Any) -> tuple[Any, ...]:
    from smalab.backend.cli_simulate import load_trajectory
    from smalab.backend.trajectories import sample

    out = []
    for p in paths:
        ref = sample(load_trajectory(p), setup.limits())
        out.append(replace(ref, name=ref.name or p.stem))
    return tuple(out)


def _figs(label: str, f: Any) -> str:
    return f"{label}: median {f.median_C:.4f} °C, worst {f.worst_C:.4f} °C over the draws"


def tune_main(args: argparse.Namespace) -> int:
    from smalab.backend.sweep_runners import runner_for
    from smalab.backend.tuning import TuneRequest, tune

    setup, unc, version = _setup_for(args)
    req = TuneRequest(
        trajectories=_sampled(args.trajectories, setup),
        controller=args.controller,
        objective=args.objective,
        budget=args.budget,
        robust=args.robust,
        seed=args.seed,
        holdout=_sampled(args.holdout, setup),
        setup=setup,
        uncertainty=unc,
        calibration_version=version,
    )
    runner, client = runner_for(args.scheduler, args.threads)
    try:

        def progress(done: int, budget: int, best: float) -> None:
            if not args.json:
                print(f"\r{min(done, budget)}/{budget} candidates, best {best:.4f}", end="", file=sys.stderr)

        result = tune(req, runner, progress)
        if not args.json:
            print(file=sys.stderr)
    finally:
        if client is not None:
            client.close()
    if args.save is not None:
        try:
            args.save.write_text(json.dumps(result.preset(args.save.stem), indent=2) + "\n")
        except OSError as exc:
            raise ValueError(f"{args.save}: cannot write: {exc}") from None
    if args.json:
        print(json.dumps(result.to_dict()))
        return 0
    names = [n for n in result.gains if n in result.current_gains]
    print(f"controller {result.controller}, objective {result.objective}, {result.evaluations} candidates")
    print("found gains:   " + ", ".join(f"{n} {result.gains[n]:.6g}" for n in names))
    print("current gains: " + ", ".join(f"{n} {result.current_gains[n]:.6g}" for n in names))
    print(f"objective: found {result.objective_found:.4f}, current {result.objective_current:.4f}")
    print(_figs("tuned on, found  ", result.found))
    print(_figs("tuned on, current", result.current))
    if result.holdout_found is not None and result.holdout_current is not None:
        print(_figs("held out, found  ", result.holdout_found))
        print(_figs("held out, current", result.holdout_current))
    if args.save is not None:
        print(f"preset written to {args.save}")
    return 0


def sweep_main(args: argparse.Namespace) -> int:
    from smalab.backend import sweep as sw
    from smalab.backend.sweep_runners import runner_for

    study = sw.load_study(args.study)
    output = args.output or args.study.with_suffix(".csv")
    if output.suffix.lower() not in (".csv", ".parquet"):
        raise ValueError(f"{output}: the results table is .csv or .parquet")
    if args.hdf5 is not None and not study.file.tables:
        raise ValueError(f"--hdf5 needs tables = true in {args.study}")
    runner, client = runner_for(args.scheduler, args.threads)
    try:
        from tqdm import tqdm

        with tqdm(total=len(study.members), unit="run", disable=args.quiet, file=sys.stderr) as bar:

            def progress(done: int, total: int) -> None:
                bar.update(done - bar.n)

            results = sw.run_study(study, runner, progress)
    finally:
        if client is not None:
            client.close()
    table = sw.rows(study, results)
    try:
        sw.write_table(table, output)
        if args.hdf5 is not None:
            sw.write_tables_hdf5(study, results, args.hdf5)
        if args.figure is not None:
            sw.summary_figure(study, table, args.figure)
    except OSError as exc:
        raise ValueError(f"cannot write the results: {exc}") from None
    failed = sum(1 for r in results if r.error)
    print(
        f"{len(table)} runs ({runner.describe()}) -> {output}"
        + (f"; {failed} stopped short" if failed else "")
    )
    return 0


def main(args: argparse.Namespace) -> int:
    return tune_main(args) if args.command == "tune" else sweep_main(args)
