"""TOML files validated by a pydantic model, each error said with its line and field.

Rig files and sweep studies both read this way: `parse_toml(text, source, Model, Error)`
gives the model, or raises Error("FILE line N, field: what is wrong; ...").
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError

M = TypeVar("M", bound=BaseModel)

_HEADER = re.compile(r"^\s*(\[\[?)\s*([A-Za-z0-9_.\-\" ]+?)\s*\]\]?\s*(#.*)?$")
_KEY = re.compile(r"^\s*([A-Za-z0-9_\-\". ]+?)\s*=")


def key_lines(text: str) -> dict[tuple[str | int, ...], int]:
    """Where each key and table sits: (path...) -> 1-based line. Array-of-tables
    entries get their index, so ("wires", 1, "channel") is the second entry's key."""
    lines: dict[tuple[str | int, ...], int] = {}
    counts: dict[tuple[str, ...], int] = {}
    table: tuple[str | int, ...] = ()
    for no, line in enumerate(text.splitlines(), start=1):
        head = _HEADER.match(line)
        if head:
            parts = tuple(part.strip().strip('"') for part in head.group(2).split("."))
            if head.group(1) == "[[":
                idx = counts.get(parts, 0)
                counts[parts] = idx + 1
                table = (*parts, idx)
                lines.setdefault(parts, no)
            else:
                # a sub-table of the latest array entry: [wires.x] after [[wires]]
                base: tuple[str | int, ...] = parts
                if parts[:1] and (parts[0],) in counts and len(parts) > 1:
                    base = (parts[0], counts[(parts[0],)] - 1, *parts[1:])
                table = base
            lines[table] = no
            continue
        key = _KEY.match(line)
        if key:
            parts = tuple(part.strip().strip('"') for part in key.group(1).split("."))
            for n in range(1, len(parts) + 1):  # a dotted key also places its tables
                lines.setdefault((*table, *parts[:n]), no)
    return lines


def locate(loc: tuple[str | int, ...], lines: dict[tuple[str | int, ...], int]) -> int | None:
    for n in range(len(loc), 0, -1):
        if loc[:n] in lines:
            return lines[loc[:n]]
    return None


def read_text(path: Path, what: str, error: type[Exception]) -> str:
    """The file's text, or `error` saying it is missing ("no such <what>") or unreadable."""
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise error(f"{path}: no such {what}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise error(f"{path}: cannot read: {exc}") from None


def parse_toml(text: str, source: str, model: type[M], error: type[Exception]) -> M:
    """The file's model, or `error` naming the line and field of every problem."""
    try:
        data: dict[str, Any] = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{source}: not valid TOML: {exc}") from None
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        lines = key_lines(text)
        msgs = []
        for err in exc.errors():
            loc = tuple(x for x in err["loc"] if not (isinstance(x, str) and x.startswith("function-")))
            where = locate(loc, lines)
            field = (
                "".join(f"[{x}]" if isinstance(x, int) else f".{x}" for x in loc).lstrip(".") or "(top level)"
            )
            at = f"line {where}, " if where is not None else ""
            msg = err["msg"].removeprefix("Value error, ")
            msgs.append(f"{source} {at}{field}: {msg}")
        raise error("; ".join(msgs)) from None
