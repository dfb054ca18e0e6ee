"""A lab's own driver, as a package outside SMA Lab would write it (docs/drivers.md).

Not hardware: a wire of the paper's thermal form (Eq. 11, dT/dt = -a2 (T - T_amb) + heat when
on), so that a rig with it runs anywhere. It imports only SMA Lab's driver interface.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from smalab.hardware.driver import Reading

CONVERSION_TICKS = 10  # a new "RTD conversion" every 10 ticks (50 Hz at 500 Hz)


class DemoDriver:
    name = "demo"

    def __init__(self, setup: Any) -> None:
        opts = dict(setup.options)
        unknown = set(opts) - {"device", "ambient_C", "heat_C_per_s", "a2_per_s"}
        if unknown:
            raise ValueError(f"unknown driver_options {sorted(unknown)}")
        self.ambient_C = float(opts.get("ambient_C", 22.0))
        self.heat_C_per_s = float(opts.get("heat_C_per_s", 5.0))  # while on, °C/s
        self.a2_per_s = float(opts.get("a2_per_s", 0.047))
        if not self.heat_C_per_s > 0:
            raise ValueError(f"heat_C_per_s must be > 0 °C/s, got {self.heat_C_per_s}")
        if not self.a2_per_s > 0:
            raise ValueError(f"a2_per_s must be > 0 /s, got {self.a2_per_s}")
        self.n_channels = len(setup.channels)
        self.watchdog_ms = float(setup.watchdog_ms)
        self.tick_s = float(setup.tick_s)
        self.T_C = [self.ambient_C] * self.n_channels
        self.on = [False] * self.n_channels
        self.ticks = 0
        self.opened = False

    def open(self) -> None:
        self.opened = True

    def close(self) -> None:
        self.on = [False] * self.n_channels
        self.opened = False

    def read(self) -> Reading:
        return Reading(T_C=tuple(self.T_C), conversion=self.ticks // CONVERSION_TICKS)

    def write(self, outputs: Sequence[bool]) -> None:
        self.on = [bool(o) for o in outputs]
        for i, on in enumerate(self.on):  # Eq. 11's form, one explicit Euler step of a tick
            heat = self.heat_C_per_s if on else 0.0
            self.T_C[i] += (heat - self.a2_per_s * (self.T_C[i] - self.ambient_C)) * self.tick_s
        self.ticks += 1

    def kick(self) -> None:
        pass

    def reset_watchdog(self) -> None:
        pass


def make(setup: Any) -> DemoDriver:
    """The entry point: smalab.drivers -> demo."""
    return DemoDriver(setup)
