"""`smalab serve`: the instrument (the loop, the API and the panel), after the start-up
check of its storage folder."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from smalab.backend import __version__
from smalab.backend.cli_args import CliError, finite, metadata_of, metadata_options


def add_parser(sub: Any) -> None:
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
    srv.add_argument("--sim-speed", type=finite, default=None, help="simulated s per wall s (default 1)")
    srv.add_argument("--storage", type=Path, default=None, help="run storage folder (default ./data)")
    srv.add_argument("--wires", type=int, default=None, help="wires on the supply (default 1)")
    srv.add_argument("--loop-rate", type=finite, default=None, help="loop rate, Hz (default 500)")
    metadata_options(srv, "every run's metadata, under its own (e.g. --meta operator=Ann)")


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
