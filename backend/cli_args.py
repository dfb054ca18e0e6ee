"""What every `smalab` command shares: the one-line error, the parser that raises it, the
number type and the --meta/--tag options."""

from __future__ import annotations

import argparse
import math
from typing import Any, NoReturn

from smalab.backend.storage.metadata import from_pairs


class CliError(Exception):
    """An error to print in one line, exit code 2."""


class Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise CliError(message)


def finite(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"not a finite number: {text!r}")
    return value


def metadata_options(parser: argparse.ArgumentParser, what: str) -> None:
    parser.add_argument("--meta", action="append", default=[], metavar="KEY=VALUE", help=what)
    parser.add_argument("--tag", action="append", default=[], metavar="TAG", help="a tag (repeat for more)")


def metadata_of(args: argparse.Namespace) -> dict[str, Any]:
    """The --meta and --tag options as run metadata (raises CliError)."""
    try:
        return from_pairs(args.meta, args.tag)
    except ValueError as exc:
        raise CliError(str(exc)) from None
