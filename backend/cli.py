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

Each command is in its own module: cli_simulate, cli_serve, cli_data (export, plot, repair)
and tuning_cli (tune, sweep); cli_args holds what they share.
"""

from __future__ import annotations

import argparse
import sys

from smalab.backend import __version__, cli_data, cli_serve, cli_simulate, tuning_cli
from smalab.backend.cli_args import CliError, Parser
from smalab.backend.trajectories import TrajectoryError


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="smalab", description="SMA Lab: temperature-feedback control of SMA wires.")
    parser.add_argument("--version", action="version", version=f"smalab {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    cli_simulate.add_parser(sub)
    cli_serve.add_parser(sub)
    cli_data.add_parsers(sub)  # export, plot, repair
    tuning_cli.add_parsers(sub)  # tune, sweep
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.command == "simulate":
            return cli_simulate.simulate(args)
        if args.command == "serve":
            return cli_serve.serve(args)
        if args.command == "repair":
            return cli_data.repair(args)
        if args.command in ("tune", "sweep"):
            try:
                return tuning_cli.main(args)
            except ValueError as exc:
                raise CliError(str(exc)) from None
        if args.command == "export":
            return cli_data.export_run(args)
        if args.command == "plot":
            return cli_data.plot_run(args)
        raise CliError(f"unknown command {args.command}")
    except (CliError, TrajectoryError) as exc:
        print(f"smalab: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
