"""The `smalab` command line.

    smalab simulate TRAJECTORY [--wire W=FILE[:CONTROLLER]]... [--wires N]
                    [--controller paper|model|planned] [--seed N] [--ambient C]
                    [--noise C] [--preheat] [--wire-offset C] [--load MPA] [--spring MPA]
                    [--csv OUT] [--json]
                    [--h5 OUT.h5] [--meta KEY=VALUE]... [--tag T]...
    smalab serve [--port N] [--storage DIR] [--meta KEY=VALUE]... [--tag T]... ...
    smalab export RUN --to netcdf|csv|parquet [--out FILE] [--storage DIR]
    smalab plot RUN [--out FIG.svg|.pdf|.png] [--storage DIR]

RUN is a run's id (in --storage, ./data by default), a run file's path, or a run's URL.

TRAJECTORY is wire 0's; each --wire gives another wire its own trajectory
(and optionally its controller); wires given none are held off.

Bad files and options print one line `smalab: error: ...` and exit 2.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any, NoReturn

from smalab.backend import __version__
from smalab.backend.control.controllers import CONTROLLERS, ControllerName
from smalab.backend.headless import RunResult, RunSetup, run
from smalab.backend.storage.errors import StorageError
from smalab.backend.storage.metadata import from_pairs
from smalab.backend.trajectories import Trajectory, TrajectoryError, parse_csv, parse_json, sample
from smalab.sim.params import LoadParams, RigParams, RTDParams

MAX_FILE_BYTES = 64 * 1024 * 1024


class CliError(Exception):
    """An error to print in one line, exit code 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise CliError(message)


def _finite(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"not a finite number: {text!r}")
    return value


FORMATS = ("netcdf", "csv", "parquet")  # export.FORMATS (not imported: xarray loads only for export)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="smalab", description="SMA Lab: temperature-feedback control of SMA wires.")
    parser.add_argument("--version", action="version", version=f"smalab {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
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
    sim.add_argument(
        "--ambient", type=_finite, default=22.0, metavar="C", help="ambient temperature, °C (22)"
    )
    sim.add_argument("--noise", type=_finite, default=0.02, metavar="C", help="RTD noise sigma, °C (0.02)")
    sim.add_argument(
        "--period-ms", type=_finite, default=200.0, metavar="MS", help="PWM period, ms (200; 20-1000)"
    )
    sim.add_argument(
        "--preheat",
        action="store_true",
        help="hold the first value until the wire reaches it (+10 s), then start the trajectory",
    )
    sim.add_argument(
        "--wire-offset",
        type=_finite,
        default=0.0,
        metavar="C",
        help="the true wire's transformation temperatures minus the model's, °C (0)",
    )
    sim.add_argument(
        "--load", type=_finite, default=0.0, metavar="MPA", help="a constant load on the wire, MPa (0)"
    )
    sim.add_argument(
        "--spring",
        type=_finite,
        default=0.0,
        metavar="MPA",
        help="a spring load: its stiffness, MPa per unit strain recovered (0: none)",
    )
    sim.add_argument("--csv", type=Path, metavar="OUT.csv", help="write one row per 2 ms tick")
    sim.add_argument("--json", action="store_true", help="print the figures as one JSON object")
    sim.add_argument("--h5", type=Path, metavar="OUT.h5", help="write the run as a run file (docs/data.md)")
    _metadata_options(sim, "the run's metadata (in --json and --h5)")

    srv = sub.add_parser("serve", help="run the instrument: the loop, the API and the panel")
    srv.add_argument("--host", default=None, help="address to bind (default 127.0.0.1)")
    srv.add_argument("--port", type=int, default=None, help="API and panel port (default 8000)")
    srv.add_argument(
        "--view-port",
        type=int,
        default=None,
        help="viser's own port, on 127.0.0.1 only (default 8080; SMALAB_VISER_PORT); browsers see the "
        "3D view at /view/ on --port",
    )
    srv.add_argument(
        "--rig",
        default=None,
        metavar="sim|serial|FILE.toml",
        help="the rig: sim (default), serial, or a rig file",
    )
    srv.add_argument(
        "--device", default=None, help="the serial board's port, for --rig serial (/dev/ttyACM0)"
    )
    srv.add_argument("--sim-speed", type=_finite, default=None, help="simulated s per wall s (default 1)")
    srv.add_argument("--storage", type=Path, default=None, help="run storage folder (default ./data)")
    srv.add_argument("--wires", type=int, default=None, help="wires on the supply (default 1)")
    srv.add_argument("--loop-rate", type=_finite, default=None, help="loop rate, Hz (default 500)")
    _metadata_options(srv, "every run's metadata, under its own (e.g. --meta operator=Ann)")

    exp = sub.add_parser("export", help="a run as netCDF, CSV or parquet (docs/data.md)")
    exp.add_argument("run", metavar="RUN", help="a run id (in --storage), a run file, or a run's URL")
    exp.add_argument("--to", required=True, choices=FORMATS, help="netcdf, csv or parquet (needs pyarrow)")
    exp.add_argument(
        "--out", type=Path, default=None, help="the file to write (default run-ID.nc/.csv/.parquet)"
    )
    exp.add_argument("--storage", type=Path, default=Path("data"), help="run storage folder (default ./data)")

    plot = sub.add_parser("plot", help="a run's figures: temperature, width, strain, stress, events")
    plot.add_argument("run", metavar="RUN", help="a run id (in --storage), a run file, or a run's URL")
    plot.add_argument("--out", type=Path, default=None, help="FIG.svg, .pdf or .png (default run-ID.svg)")
    plot.add_argument(
        "--storage", type=Path, default=Path("data"), help="run storage folder (default ./data)"
    )

    rep = sub.add_parser(
        "repair", help="rebuild a damaged run index from the run files (stop the server first)"
    )
    rep.add_argument("--storage", type=Path, default=Path("data"), help="run storage folder (default ./data)")
    rep.add_argument("--rebuild", action="store_true", help="rebuild the index even if it reads as sound")
    from smalab.backend.tuning_cli import add_parsers

    add_parsers(sub)  # tune, sweep
    return parser


def _metadata_options(parser: argparse.ArgumentParser, what: str) -> None:
    parser.add_argument("--meta", action="append", default=[], metavar="KEY=VALUE", help=what)
    parser.add_argument("--tag", action="append", default=[], metavar="TAG", help="a tag (repeat for more)")


def metadata_of(args: argparse.Namespace) -> dict[str, Any]:
    """The --meta and --tag options as run metadata (raises CliError)."""
    try:
        return from_pairs(args.meta, args.tag)
    except ValueError as exc:
        raise CliError(str(exc)) from None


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


def serve(args: argparse.Namespace) -> int:
    import uvicorn
    from pydantic import ValidationError

    from smalab.backend.api.app import create_app
    from smalab.backend.settings import Settings

    overrides = {
        "host": args.host,
        "port": args.port,
        "viser_port": args.view_port,
        "rig": args.rig,
        "device": args.device,
        "sim_speed": args.sim_speed,
        "storage_dir": args.storage,
        "n_wires": args.wires,
        "loop_rate_hz": args.loop_rate,
        "run_metadata": metadata_of(args) or None,
    }
    try:
        settings = Settings(**{k: v for k, v in overrides.items() if v is not None})
    except ValidationError as exc:
        msgs = "; ".join(f"{'.'.join(map(str, e['loc'])) or 'settings'}: {e['msg']}" for e in exc.errors())
        raise CliError(msgs) from None
    from smalab.backend.rigfile import RigFileError

    try:
        spec, settings = settings.rig_spec()
    except RigFileError as exc:
        raise CliError(str(exc)) from None
    host = f"[{settings.host}]" if ":" in settings.host else settings.host
    where = f" on {spec.device}" if spec.device else ""
    notes = check_storage(settings.storage_dir, settings.storage_min_free_mb, spec.name)
    print(f"SMA Lab {__version__}: rig {spec.name!r} ({spec.driver}{where}, from {spec.source})", flush=True)
    print(f"Storage {settings.storage_dir.resolve()}", flush=True)
    for note in notes:
        print(f"Warning: {note}", flush=True)
    print(f"Panel and API at http://{host}:{settings.port}/  (API docs at /docs)", flush=True)
    from smalab.backend.api.telemetry import PER_MESSAGE_DEFLATE

    uvicorn.run(
        create_app(settings), host=settings.host, port=settings.port, log_level="warning",
        ws_per_message_deflate=PER_MESSAGE_DEFLATE,
    )  # fmt: skip
    return 0


def check_storage(folder: Path, min_free_mb: float, rig_name: str) -> list[str]:
    """The start-up check of the storage folder, before the server starts: raises CliError
    (one line, exit 2) for an index that cannot be used; returns what to tell the user
    (read-only for lack of space, run files re-indexed, a calibration that cannot be used)."""
    from smalab.backend.calibration.store import CalibrationStore, slug
    from smalab.backend.storage.check import open_storage
    from smalab.backend.storage.errors import CorruptIndex, StorageError

    try:
        storage = open_storage(folder, min_free_mb)
    except CorruptIndex as exc:
        raise CliError(f"{exc}; `smalab repair --storage {folder}` rebuilds it from the run files") from None
    except StorageError as exc:
        raise CliError(str(exc)) from None
    notes = storage.notes()
    storage.close()
    try:
        problem = CalibrationStore(folder / "calibrations" / slug(rig_name)).problem
    except OSError as exc:
        problem = f"calibrations cannot be read: {exc}"
    if problem is not None:
        notes.append(problem)
    return notes


def repair(args: argparse.Namespace) -> int:
    from smalab.backend.storage.check import repair_storage
    from smalab.backend.storage.errors import StorageError

    try:
        report = repair_storage(args.storage, rebuild=args.rebuild)
    except (StorageError, OSError) as exc:
        raise CliError(str(exc)) from None
    for line in report.lines():
        print(line)
    return 0


def run_source(run: str, storage: Path) -> str | Path:
    """RUN as what load_run reads: a URL as it is, an existing file, or a run id's file in
    `storage` (raises CliError)."""
    if run.startswith(("http://", "https://")):
        return run
    path = Path(run)
    if path.exists():
        return path
    if not run.isdigit():
        raise CliError(f"{run}: no such file, and not a run id")
    rid = int(run)
    named = storage / "runs" / f"run-{rid:06d}.h5"
    if named.exists():
        return named
    found = stored_path(storage, rid)
    if found is None:
        raise CliError(f"run {rid}: not in {storage} (give --storage DIR, or the run file's path)")
    return found


def stored_path(storage: Path, rid: int) -> Path | None:
    """Run `rid`'s file as the index (opened read-only) lists it, if it does."""
    import sqlite3

    db_path = storage / "index.sqlite"
    if not db_path.exists():
        return None
    try:
        db = sqlite3.connect(f"file:{db_path.resolve()}?mode=ro", uri=True)
        try:
            row = db.execute("SELECT path FROM runs WHERE id = ?", (rid,)).fetchone()
        finally:
            db.close()
    except sqlite3.Error:
        return None
    if row is None or not row[0]:
        return None
    p = Path(row[0])
    p = p if p.is_absolute() else storage / p
    return p if p.exists() else None


def _load(args: argparse.Namespace) -> tuple[Any, str]:
    """The run's Dataset, and the stem to name what is made from it."""
    from smalab.load import load_run

    source = run_source(args.run, args.storage)
    try:
        ds = load_run(source)
    except (StorageError, OSError, ValueError) as exc:
        raise CliError(str(exc)) from None
    except Exception as exc:  # httpx's errors for a URL
        raise CliError(f"{source}: {exc}") from None
    stem = Path(source).stem if isinstance(source, Path) else f"run-{int(ds.attrs.get('run_id', 0)):06d}"
    return ds, stem


def export_run(args: argparse.Namespace) -> int:
    from smalab.backend.export import SUFFIX, ExportError, write

    ds, stem = _load(args)
    out = args.out or Path(stem + SUFFIX[args.to])
    try:
        write(ds, out, args.to)
    except ExportError as exc:
        raise CliError(str(exc)) from None
    except OSError as exc:
        raise CliError(f"{out}: cannot write: {exc}") from None
    print(out)
    return 0


def plot_run(args: argparse.Namespace) -> int:
    from smalab.backend.plots import run_figure, save

    ds, stem = _load(args)
    out = args.out or Path(stem + ".svg")
    try:
        save(run_figure(ds), out)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    except OSError as exc:
        raise CliError(f"{out}: cannot write: {exc}") from None
    print(out)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.command == "simulate":
            return simulate(args)
        if args.command == "serve":
            return serve(args)
        if args.command == "repair":
            return repair(args)
        if args.command in ("tune", "sweep"):
            from smalab.backend import tuning_cli

            try:
                return tuning_cli.main(args)
            except ValueError as exc:
                raise CliError(str(exc)) from None
        if args.command == "export":
            return export_run(args)
        if args.command == "plot":
            return plot_run(args)
        raise CliError(f"unknown command {args.command}")
    except (CliError, TrajectoryError) as exc:
        print(f"smalab: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
