"""Drivers by name: the entry-point group `smalab.drivers` (docs/drivers.md).

A rig file's `driver = "NAME"` is the name of an entry point in this group. The
built-in drivers register there too (pyproject.toml); a lab adds its own (an
NI-DAQmx or LabJack board, say) in a package of its own that declares

    [project.entry-points."smalab.drivers"]
    labjack = "my_lab_driver:make"

where `make(setup: DriverSetup) -> Driver` builds the driver without touching
the device (`Driver.open` does that, in the loop process).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib.metadata import EntryPoint, entry_points
from typing import Any

from smalab.hardware.driver import Driver

GROUP = "smalab.drivers"

# What pyproject.toml registers for the built-in drivers. Used where the install's metadata
# lacks them (a checkout whose editable install predates the entry points); a test checks
# that pyproject and the installed metadata say the same.
BUILT_IN: Mapping[str, str] = {
    "sim": "smalab.hardware.sim_driver:from_setup",
    "serial": "smalab.hardware.serial_driver:from_setup",
    "s626": "smalab.hardware.s626_driver:from_setup",
}


@dataclass(frozen=True)
class DriverSetup:
    """What a driver is built from: the rig's shape and the rig file's settings for it."""

    name: str  # the entry-point name the rig file gave
    channels: tuple[int, ...]  # each wire's channel ([[wires]] channel), in wire order
    tick_s: float  # the loop's tick, s
    watchdog_ms: float  # the outputs must go off if not kicked for this long, ms
    supply_current_A: float  # the supply's current through a wire that is on, A
    seed: int = 0
    options: Mapping[str, Any] = field(default_factory=dict)  # the rig file's [driver_options] table
    config: Any = None  # a built-in driver's own configuration, resolved from its rig-file section


DriverFactory = Callable[[DriverSetup], Driver]


class UnknownDriver(ValueError):
    """A driver name that no installed package registers (the message lists those that are)."""


class DriverLoadError(ValueError):
    """A registered driver whose entry point cannot be imported or is not a factory."""


def _entry_points() -> dict[str, list[EntryPoint]]:
    found: dict[str, list[EntryPoint]] = {}
    for ep in entry_points(group=GROUP):
        if all(ep.value != other.value for other in found.get(ep.name, [])):
            found.setdefault(ep.name, []).append(ep)
    for name, value in BUILT_IN.items():
        found.setdefault(name, [EntryPoint(name, value, GROUP)])
    return found


def installed() -> dict[str, str]:
    """Every driver name installed, with what it points to ("module:attribute")."""
    return {name: " or ".join(ep.value for ep in eps) for name, eps in sorted(_entry_points().items())}


def unknown(name: str) -> UnknownDriver:
    """The error for a name no installed package registers, listing those that are."""
    return UnknownDriver(
        f'no driver "{name}" is installed; installed drivers: {", ".join(installed())} '
        f"(a driver registers under the entry-point group {GROUP!r}: docs/drivers.md)"
    )


def factory(name: str) -> DriverFactory:
    """The factory registered as `name`; UnknownDriver or DriverLoadError in words."""
    eps = _entry_points().get(name)
    if not eps:
        raise unknown(name)
    if len(eps) > 1:
        raise DriverLoadError(
            f'driver "{name}" is registered more than once ({", ".join(ep.value for ep in eps)}): '
            "uninstall one of the packages"
        )
    ep = eps[0]
    try:
        made = ep.load()
    except Exception as exc:
        raise DriverLoadError(
            f'driver "{name}" ({ep.value}) cannot be loaded: {type(exc).__name__}: {exc}'
        ) from exc
    if not callable(made):
        raise DriverLoadError(f'driver "{name}" ({ep.value}) is not a factory (a callable of a DriverSetup)')
    return made  # type: ignore[no-any-return]


def make(setup: DriverSetup) -> Driver:
    """The driver the setup names, built (not opened); a wrong channel count is refused."""
    driver = factory(setup.name)(setup)
    n = getattr(driver, "n_channels", None)
    if n != len(setup.channels):
        raise ValueError(f'driver "{setup.name}" made {n} channels for a rig of {len(setup.channels)} wires')
    return driver
