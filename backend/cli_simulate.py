"""`smalab simulate`: a trajectory on the simulated rig, the paper's figures printed
(and optionally the run as CSV or a run file)."""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

from smalab.backend.cli_args import CliError, finite, metadata_of, metadata_options
from smalab.backend.control.controllers import CONTROLLERS, ControllerName
from smalab.backend.headless import RunResult, RunSetup, run
from smalab.backend.storage.errors import StorageError
from smalab.backend.trajectories import Trajectory, parse_csv, parse_json, sample
from smalab.sim.params import LoadParams, RigParams, RTDParams

MAX_FILE_BYTES = 64 * 1024 * 1024


def add_parser(sub: Any) -> None:
    sim = sub.add_parser(
        "simulate", help="run a trajectory on the simulated rig and print the paper's figures"
    )
    sim.add_argument(
        "trajectory", type=Path, help="a trajectory as JSON, or a CSV with header t_s,T_C or t_s,strain"
    )
    sim.add_argument(
        "--wire",
        action="append",
        default=[],
        metavar="W=FILE[:CONTROLLER]",
        help="wire W's own trajectory (and controller); repeat for more wires",
    )
    sim.add_argument(
        "--wires", type=int, default=None, metavar="N", help="wires on the supply (default: as many as given)"
    )
    sim.add_argument("--controller", choices=CONTROLLERS, default="paper", help="default: paper")
    sim.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    sim.add_argument("--ambient", type=finite, default=22.0, metavar="C", help="ambient temperature, °C (22)")
    sim.add_argument("--noise", type=finite, default=0.02, metavar="C", help="RTD noise sigma, °C (0.02)")
    sim.add_argument(
        "--period-ms", type=finite, default=200.0, metavar="MS", help="PWM period, ms (200; 20-1000)"
    )
    sim.add_argument(
        "--preheat",
        action="store_true",
        help="hold the first value until the wire reaches it (+10 s), then start the trajectory",
    )
    sim.add_argument(
        "--wire-offset",
        type=finite,
        default=0.0,
        metavar="C",
        help="the true wire's transformation temperatures minus the model's, °C (0)",
    )
    sim.add_argument(
        "--load", type=finite, default=0.0, metavar="MPA", help="a constant load on the wire, MPa (0)"
    )
    sim.add_argument(
        "--spring",
        type=finite,
        default=0.0,
        metavar="MPA",
        help="a spring load: its stiffness, MPa per unit strain recovered (0: none)",
    )
    sim.add_argument("--csv", type=Path, metavar="OUT.csv", help="write one row per 2 ms tick")
    sim.add_argument("--json", action="store_true", help="print the figures as one JSON object")
    sim.add_argument("--h5", type=Path, metavar="OUT.h5", help="write the run as a run file (docs/data.md)")
    metadata_options(sim, "the run's metadata (in --json and --h5)")


def load_trajectory(path: Path) -> Trajectory:
    """Read a JSON or CSV trajectory file (raises CliError / TrajectoryError)."""
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise CliError(f"{path}: {size} bytes is over the {MAX_FILE_BYTES} byte limit")
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise CliError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise CliError(f"{path}: cannot read: {exc}") from None
    if path.suffix.lower() == ".csv" or text.lstrip().startswith("t_s"):
        return parse_csv(text, name=path.stem)
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise CliError(f"{path}: not valid JSON: {exc.msg} at line {exc.lineno} column {exc.colno}") from None
    return parse_json(data)


def summary(
    result: RunResult, controller: str, seed: int, controllers: list[str] | None = None
) -> dict[str, object]:
    """Wire 0's figures at the top level (as before per-wire programs); with several
    wires, every wire's under `wires`."""
    m = result.metrics[0]
    out: dict[str, object] = {
        "controller": controller,
        "seed": seed,
        **m.to_dict(),
        "duration_s": float(len(result.table.t_s) * result.table.tick_s),
        "trajectory_start_s": float(result.table.t_s[0] - result.table.t_traj_s[0]),
        "warnings": list(result.warnings),
    }
    if len(result.metrics) > 1:
        names = controllers or [controller] * len(result.metrics)
        out["wires"] = [
            {"wire": w, "controller": names[w] if mw.kind != "off" else "off", **mw.to_dict()}
            for w, mw in enumerate(result.metrics)
        ]
    return out


def wire_programs(
    args: argparse.Namespace,
) -> tuple[dict[int, tuple[Trajectory, ControllerName]], int]:
    """Each wire's trajectory and controller (wire 0: TRAJECTORY), and the number of wires."""
    progs: dict[int, tuple[Trajectory, ControllerName]] = {
        0: (load_trajectory(args.trajectory), args.controller)
    }
    for item in args.wire:
        wire_text, sep, rest = item.partition("=")
        if not sep or not wire_text.strip().isdigit() or not rest:
            raise CliError(f"--wire {item!r}: give it as W=FILE or W=FILE:CONTROLLER (e.g. 1=ramp.json)")
        w = int(wire_text)
        path_text, controller = rest, args.controller
        head, colon, tail = rest.rpartition(":")
        if colon and tail in CONTROLLERS:
            path_text, controller = head, tail
        if w in progs:
            raise CliError(f"--wire {item!r}: wire {w} already has a trajectory")
        progs[w] = (load_trajectory(Path(path_text)), controller)
    n = args.wires if args.wires is not None else max(progs) + 1
    if n < 1 or max(progs) >= n:
        raise CliError(f"--wires {n}: the trajectories name wires up to {max(progs)}")
    return progs, n


def simulate(args: argparse.Namespace) -> int:
    if args.noise < 0:
        raise CliError(f"--noise must be >= 0, got {args.noise}")
    if args.spring < 0:
        raise CliError(f"--spring must be >= 0 MPa per unit strain, got {args.spring}")
    progs, n_wires = wire_programs(args)
    base = RigParams()
    rig = replace(
        base,
        ambient_C=args.ambient,
        rtd=RTDParams(noise_C=args.noise),
        true_wire=base.true_wire.shifted(args.wire_offset),
        n_wires=n_wires,
        load=LoadParams(
            kind="spring" if args.spring else "constant", sigma_MPa=args.load, stiffness_MPa=args.spring
        ),
    )
    if not 20.0 <= args.period_ms <= 1000.0 or abs(args.period_ms / 2.0 - round(args.period_ms / 2.0)) > 1e-9:
        raise CliError(
            f"--period-ms must be a whole number of 2 ms ticks in 20-1000 ms, got {args.period_ms:g}"
        )
    setup = RunSetup(
        rig=rig, controller=args.controller, seed=args.seed, preheat=args.preheat, period_ms=args.period_ms
    )
    refs = [sample(progs[w][0], setup.limits()) if w in progs else None for w in range(n_wires)]
    controllers: list[ControllerName] = [
        progs[w][1] if w in progs else args.controller for w in range(n_wires)
    ]
    try:
        result = run(refs, setup, controllers)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    meta = metadata_of(args)
    if args.csv is not None:
        try:
            result.table.save_csv(args.csv)
        except OSError as exc:
            raise CliError(f"{args.csv}: cannot write: {exc}") from None
    if args.h5 is not None:
        from smalab.backend.export import write_simulated

        specs = [progs[w][0].model_dump(exclude_none=True) if w in progs else None for w in range(n_wires)]
        try:
            write_simulated(args.h5, result.table, setup, specs, list(controllers), meta)
        except (OSError, StorageError) as exc:
            raise CliError(f"{args.h5}: cannot write: {exc}") from None
    out = summary(result, args.controller, args.seed, list(controllers))
    if meta:
        out["metadata"] = meta
    for w in result.warnings:
        print(f"smalab: warning: {w}", file=sys.stderr)
    if args.json:
        print(json.dumps(out))
    else:
        for key, value in out.items():
            if key not in ("warnings", "wires") and value is not None:
                print(f"{key:32s} {value:.6g}" if isinstance(value, float) else f"{key:32s} {value}")
        for wi, mw in enumerate(result.metrics if len(result.metrics) > 1 else ()):
            figs = ", ".join(f"{k} {v:.6g}" for k, v in mw.to_dict().items() if isinstance(v, float))
            print(f"wire {wi} ({controllers[wi] if mw.kind != 'off' else 'off'}, {mw.kind}): {figs}")
    return 0
