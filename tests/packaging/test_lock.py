"""The lock files pin what pyproject.toml asks for (offline; `scripts/lock --check`, which
scripts/test runs, compares them with a fresh resolution)."""

from __future__ import annotations

import re
import sys
import tomllib
from pathlib import Path

import pytest
from packaging.markers import default_environment
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

ROOT = Path(__file__).resolve().parents[2]
PIN = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([^\s;\\]+)\s*(?:;\s*([^\\]+?))?\s*\\?$")


def _pins(path: Path) -> dict[str, str]:
    """name -> version for this interpreter (a universal lock may pin per Python version)."""
    env = default_environment()
    out: dict[str, str] = {}
    for line in path.read_text().splitlines():
        m = PIN.match(line)
        if m is None:
            continue
        name, version, marker = m.groups()
        if marker is None or Requirement(f"x; {marker}").marker.evaluate(env):  # type: ignore[union-attr]
            out[canonicalize_name(name)] = version
    return out


def _project() -> dict[str, list[str]]:
    with (ROOT / "pyproject.toml").open("rb") as f:
        project = tomllib.load(f)["project"]
    return {"": project["dependencies"], "dev": project["optional-dependencies"]["dev"]}


@pytest.mark.parametrize(("lock", "groups"), [("lock.txt", ("", "dev")), ("lock-runtime.txt", ("",))])
def test_the_lock_pins_every_dependency_within_pyprojects_bounds(lock: str, groups: tuple[str, ...]) -> None:
    pins = _pins(ROOT / "requirements" / lock)
    for group in groups:
        for text in _project()[group]:
            req = Requirement(text)
            if req.marker is not None and not req.marker.evaluate():
                continue
            name = canonicalize_name(req.name)
            assert name in pins, f"requirements/{lock} does not pin {req.name}: run scripts/lock"
            assert req.specifier.contains(pins[name], prereleases=True), (
                f"requirements/{lock} pins {req.name}=={pins[name]}, outside pyproject's {req.specifier}: "
                "run scripts/lock"
            )


def test_the_runtime_lock_has_the_development_locks_pins() -> None:
    dev, runtime = (
        _pins(ROOT / "requirements" / "lock.txt"),
        _pins(ROOT / "requirements" / "lock-runtime.txt"),
    )
    assert set(runtime) <= set(dev)
    assert {n: v for n, v in dev.items() if n in runtime} == runtime


def test_this_environment_has_the_locked_versions() -> None:
    """scripts/setup installed the lock: what runs the tests is what the lock says."""
    from importlib.metadata import PackageNotFoundError, version

    wrong = {}
    for name, pinned in _pins(ROOT / "requirements" / "lock.txt").items():
        try:
            have = version(name)
        except PackageNotFoundError:
            have = None
        if have != pinned:
            wrong[name] = (pinned, have)
    assert not wrong, f"installed versions differ from requirements/lock.txt (pinned, installed): {wrong}"
    assert sys.version_info >= (3, 11)
