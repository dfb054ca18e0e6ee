"""A rig's calibrations, versioned on disk: calibrations/<rig>/v<N>/calibration.json
(with its figures beside it) and active.json naming the one in use.

A version is never changed once written; a new fit is a new version. Version 0
is not stored: it means the rig file's own values.

A version whose file cannot be read (not JSON, not an object, unreadable) is
skipped, with one logged line naming its path: it is not listed, and `get`
gives None. A bad active one (or a bad active.json) means the rig file's
values are used, and `problem` says why, for the health to report.
"""

from __future__ import annotations

import json
import logging
import math
import os
import re
import time
from dataclasses import asdict, is_dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from smalab.backend.control.controllers import PlantKnowledge
from smalab.backend.control.feedforward import Eq13
from smalab.sim.params import ThermalParams

log = logging.getLogger("smalab")


def plant_with_thermal(plant: PlantKnowledge, thermal: dict[str, Any]) -> PlantKnowledge:
    """What the controllers know once a stored thermal fit (a record's "thermal") is in use:
    its room, RTD lag, Eqs. 11-12 parameters and Eq. 13 line over the rig file's."""
    return replace(
        plant,
        ambient_C=thermal["ambient_C"],
        sensor_lag_s=thermal["lag_s"],
        thermal=ThermalParams(**thermal["params"]),
        eq13=Eq13(thermal["eq13_slope_A2_per_C"], thermal["eq13_intercept_A2"]),
    )


def jsonable(value: Any) -> Any:
    """Dataclasses, numpy values and NaN/inf (as None) into plain JSON values."""
    if is_dataclass(value) and not isinstance(value, type):
        return jsonable(asdict(value))
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, np.generic):
        return jsonable(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def slug(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", name).strip("-") or "rig"


def _read_json(path: Path) -> tuple[Any, str | None]:
    """(the JSON value in `path`, None) or (None, why it cannot be read)."""
    try:
        return json.loads(path.read_text(encoding="utf-8")), None
    except json.JSONDecodeError as exc:
        return None, f"not valid JSON ({exc.msg} at line {exc.lineno} column {exc.colno})"
    except UnicodeDecodeError:
        return None, "not UTF-8 text"
    except OSError as exc:
        return None, f"cannot be read ({exc.strerror or exc})"


class CalibrationStore:
    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.folder.mkdir(parents=True, exist_ok=True)
        self._logged: set[tuple[Path, str]] = set()

    def folder_for(self, version: int) -> Path:
        return self.folder / f"v{version}"

    def _numbers(self) -> list[int]:
        """Every version that has a calibration.json, readable or not."""
        out = []
        for p in self.folder.glob("v*/calibration.json"):
            with_digits = p.parent.name[1:]
            if with_digits.isdigit():
                out.append(int(with_digits))
        return sorted(out)

    def versions(self) -> list[int]:
        """The versions that can be read (a bad one is skipped, logged once)."""
        return [v for v in self._numbers() if self.get(v) is not None]

    def unreadable(self) -> dict[int, str]:
        """The versions whose file cannot be read, each with why (its path in the text)."""
        out = {}
        for v in self._numbers():
            why = self._check(v)[1]
            if why is not None:
                out[v] = why
        return out

    def _check(self, version: int) -> tuple[dict[str, Any] | None, str | None]:
        path = self.folder_for(version) / "calibration.json"
        if not path.exists():
            return None, None
        data, why = _read_json(path)
        if why is None and not isinstance(data, dict):
            why = f"not a calibration record (a JSON {type(data).__name__})"
        if why is not None:
            why = f"calibration {path} is {why}" if why.startswith("not") else f"calibration {path} {why}"
            self._log_once(path, why)
            return None, why
        return data, None

    def _log_once(self, path: Path, why: str) -> None:
        if (path, why) not in self._logged:
            self._logged.add((path, why))
            log.error("%s; skipped", why)

    def get(self, version: int) -> dict[str, Any] | None:
        """A version's record; None if there is none or it cannot be read (logged once)."""
        return self._check(version)[0]

    def new_version(self) -> tuple[int, Path]:
        """A fresh version number and its (empty) folder, for the figures to go in first."""
        n = max(self._numbers(), default=0) + 1
        while True:
            folder = self.folder_for(n)
            try:
                folder.mkdir()
                return n, folder
            except FileExistsError:
                n += 1

    def write(self, version: int, record: dict[str, Any]) -> dict[str, Any]:
        record = {**jsonable(record), "version": version, "created_s": time.time()}
        path = self.folder_for(version) / "calibration.json"
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(record, indent=1, allow_nan=False))
        os.replace(tmp, path)  # a crash leaves the old state or the whole new file
        return record

    def _active(self) -> tuple[int | None, str | None]:
        """(the active version or None for the rig file's values, why the one named cannot be used)."""
        path = self.folder / "active.json"
        if not path.exists():
            return None, None
        data, why = _read_json(path)
        if why is None and not isinstance(data, dict):
            why = "not an object"
        if why is not None:
            text = f"{path} is {why}" if why.startswith("not") else f"{path} {why}"
            self._log_once(path, text)
            return None, f"{text}; using the rig file's values"
        v = data.get("version")
        if v is None:
            return None, None
        if not isinstance(v, int) or isinstance(v, bool):
            return None, f"{path} names no version ({v!r}); using the rig file's values"
        record, bad = self._check(v)
        if record is None:
            return None, f"{bad or f'calibration {v} does not exist'}; using the rig file's values"
        return v, None

    @property
    def active(self) -> int | None:
        """The version in use; None: the rig file's values (also when the active one is bad)."""
        return self._active()[0]

    @property
    def problem(self) -> str | None:
        """Why the active calibration cannot be used (the rig file's values are used instead)."""
        return self._active()[1]

    def activate(self, version: int | None) -> None:
        if version is not None and self.get(version) is None:
            raise KeyError(version)
        tmp = self.folder / "active.tmp"
        tmp.write_text(json.dumps({"version": version, "since_s": time.time()}))
        os.replace(tmp, self.folder / "active.json")
