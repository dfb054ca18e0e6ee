"""The driver interface every rig speaks: read the sensors, switch the outputs.

A real board converts its RTDs slower than the loop ticks (about 50 Hz), so a
`Reading` carries the latest conversion and its sequence number; the outputs
are switched every tick; and the board keeps its own watchdog that turns
every output off when it has not been kicked for `watchdog_ms`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Protocol


class Fault(StrEnum):
    """What a driver can report of its own accord."""

    SENSOR_OPEN = "sensor_open"  # RTD lead broken: reading far above range
    SENSOR_SHORT = "sensor_short"  # RTD shorted: reading far below range
    WATCHDOG = "watchdog"  # not kicked in time: the outputs were forced off
    COMMS = "comms"  # the board stopped answering
    BOARD_OVERTEMP = "board_overtemp"  # the board's own over-temperature trip latched
    SENSOR_FAULT = "sensor_fault"  # the RTD amplifier reported another fault (REFIN/RTDIN, voltage)


@dataclass(frozen=True)
class Reading:
    """One read of the rig. Temperatures in °C, one per wire."""

    T_C: tuple[float, ...]
    conversion: int  # increases with each new RTD conversion
    encoder_counts: tuple[int, ...] | None = None  # per wire, where fitted
    T_true_C: tuple[float, ...] | None = None  # the simulated rig's truth (never on hardware)
    joint_counts: tuple[int, ...] | None = None  # per joint (a rig's [[joint]]), its angle sensor's counts
    faults: frozenset[Fault] = field(default_factory=frozenset)

    def __post_init__(self) -> None:
        if any(isinstance(t, float) and math.isnan(t) for t in self.T_C):
            object.__setattr__(self, "faults", self.faults | {Fault.SENSOR_OPEN})


class Driver(Protocol):
    """A rig's I/O. Every call is quick and never blocks for long: the loop
    calls read, write and kick once per tick."""

    name: str
    n_channels: int
    watchdog_ms: float

    def open(self) -> None: ...

    def close(self) -> None:
        """Turn every output off and release the device."""
        ...

    def read(self) -> Reading: ...

    def write(self, outputs: Sequence[bool]) -> None:
        """Switch each output channel on or off for the coming tick."""
        ...

    def kick(self) -> None:
        """Feed the hardware watchdog."""
        ...

    def reset_watchdog(self) -> None:
        """Clear a latched watchdog trip (the operator's reset)."""
        ...
