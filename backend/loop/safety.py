"""The safety checks the loop makes every tick. No clock, no I/O: the tick
number and the reading come in, a trip reason (or None) goes out.

Trips: temperature above the limit; duty above the limit over a sliding
window; sensor open / short (outside the plausible range, or NaN); a sensor
stuck at one value while its wire is heated; an implausible rate of change;
the driver's own faults (watchdog, comms).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from smalab.hardware.driver import Fault, Reading


@dataclass(frozen=True)
class SafetyLimits:
    max_temperature_C: float = 90.0
    duty_limit: float = 0.9  # fraction of ticks on, per wire, over duty_window_s
    duty_window_s: float = 1.0
    min_plausible_C: float = -30.0  # below: a shorted RTD
    max_plausible_C: float = 300.0  # above: an open RTD
    max_rate_C_per_s: float = 50.0  # faster than any heating this supply can do
    stuck_s: float = 5.0  # the same reading this long while heated: stuck

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if not math.isfinite(value):
                raise ValueError(f"safety {name} must be finite, got {value}")
        if not 0 < self.duty_limit <= 1:
            raise ValueError(f"duty_limit must be in (0, 1], got {self.duty_limit}")
        if self.duty_window_s <= 0 or self.stuck_s <= 0 or self.max_rate_C_per_s <= 0:
            raise ValueError("duty_window_s, stuck_s and max_rate_C_per_s must be > 0")


class SafetyMonitor:
    def __init__(self, limits: SafetyLimits, n_wires: int, tick_s: float) -> None:
        self.limits = limits
        self.n = n_wires
        self.tick_s = tick_s
        self._window = max(1, round(limits.duty_window_s / tick_s))
        self._on = np.zeros((self._window, n_wires), dtype=np.bool_)
        self._on_count = np.zeros(n_wires, dtype=np.int64)
        self._last_T: list[float | None] = [None] * n_wires
        self._last_conv: int | None = None
        self._last_conv_tick = 0
        self._same_since: list[int] = [0] * n_wires
        self._heated_since_change: list[bool] = [False] * n_wires

    def check(self, tick: int, reading: Reading, outputs: Sequence[bool]) -> str | None:
        """Account for this tick's reading and the outputs that were on; a trip reason or None."""
        lim = self.limits
        for fault in reading.faults:
            if fault is Fault.WATCHDOG:
                return "driver watchdog: the outputs were not refreshed in time"
            if fault is Fault.COMMS:
                return "driver lost contact with the board"
            if fault is Fault.SENSOR_OPEN:
                return "RTD open circuit reported by the driver"
            if fault is Fault.SENSOR_SHORT:
                return "RTD short circuit reported by the driver"
            if fault is Fault.BOARD_OVERTEMP:
                return "the board's own over-temperature trip turned the outputs off"
            return f"driver fault: {fault.value}"
        slot = tick % self._window
        self._on_count -= self._on[slot]
        self._on[slot] = outputs
        self._on_count += self._on[slot]
        for w in range(self.n):
            T = reading.T_C[w]
            if math.isnan(T) or T > lim.max_plausible_C:
                return f"RTD on wire {w} reads {T} °C: open circuit"
            if T < lim.min_plausible_C:
                return f"RTD on wire {w} reads {T:.2f} °C: short circuit"
            if T > lim.max_temperature_C:
                return f"wire {w} at {T:.2f} °C is above the limit {lim.max_temperature_C:g} °C"
            duty = self._on_count[w] / self._window
            if duty > lim.duty_limit and tick >= self._window - 1:
                return (
                    f"wire {w} duty {duty:.2f} over {lim.duty_window_s:g} s is above "
                    f"the limit {lim.duty_limit:g}"
                )
            if outputs[w]:
                self._heated_since_change[w] = True
        if self._last_conv is None:
            # The conversion a monitor is born with may be held from before a reset (a board
            # that froze and resumed, its wire cooled meanwhile): no baseline for the rate; the
            # first conversion that arrives during the monitor's life is.
            self._last_conv = reading.conversion
            self._last_conv_tick = tick
            self._same_since = [tick] * self.n
        elif reading.conversion != self._last_conv:
            dt_conv = (tick - self._last_conv_tick) * self.tick_s
            for w in range(self.n):
                T = reading.T_C[w]
                last = self._last_T[w]
                if last is not None and dt_conv > 0:
                    rate = abs(T - last) / dt_conv
                    if rate > lim.max_rate_C_per_s:
                        return (
                            f"RTD on wire {w} changed {rate:.0f} °C/s, faster than the "
                            f"limit {lim.max_rate_C_per_s:g} °C/s"
                        )
                if last is None or T != last:
                    self._same_since[w] = tick
                    self._heated_since_change[w] = False
                self._last_T[w] = T
            self._last_conv = reading.conversion
            self._last_conv_tick = tick
        for w in range(self.n):
            stuck_for = (tick - self._same_since[w]) * self.tick_s
            if self._heated_since_change[w] and stuck_for > lim.stuck_s:
                return (
                    f"RTD on wire {w} stuck at {reading.T_C[w]:.2f} °C for {stuck_for:.1f} s "
                    "while its wire was heated"
                )
        return None
