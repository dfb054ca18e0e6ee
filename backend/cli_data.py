"""The data commands: `smalab export` and `smalab plot` (a run by id, file or URL) and
`smalab repair` (a damaged run index rebuilt from the run files)."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import Any

from smalab.backend.cli_args import CliError
from smalab.backend.storage.errors import StorageError

FORMATS = ("netcdf", "csv", "parquet")  # export.FORMATS (not imported: xarray loads only for export)


def add_parsers(sub: Any) -> None:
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


def repair(args: argparse.Namespace) -> int:
    from smalab.backend.storage.check import repair_storage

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


def _make(
    args: argparse.Namespace, suffix: str, make: Callable[[Any, Path], None], refused: type[Exception]
) -> int:
    """Load the run, make `args.out` (or the run's stem + `suffix`) from it, print its path;
    `refused` (what `make` raises for data it cannot make it from) and a write error in words."""
    ds, stem = _load(args)
    out = args.out or Path(stem + suffix)
    try:
        make(ds, out)
    except refused as exc:
        raise CliError(str(exc)) from None
    except OSError as exc:
        raise CliError(f"{out}: cannot write: {exc}") from None
    print(out)
    return 0


def export_run(args: argparse.Namespace) -> int:
    from smalab.backend.export import SUFFIX, ExportError, write

    return _make(args, SUFFIX[args.to], lambda ds, out: write(ds, out, args.to), ExportError)


def plot_run(args: argparse.Namespace) -> int:
    from smalab.backend.plots import run_figure, save

    return _make(args, ".svg", lambda ds, out: save(run_figure(ds), out), ValueError)
