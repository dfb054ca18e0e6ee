"""What a SAMPLE's latches say (docs/protocol.md): the board's state bits and each wire's
RTD fault bits, as the loop's `Fault`s. Pure: the driver (`hardware/serial_driver.py`)
decides when they count (not while a RESET is unanswered, nor from a sample older than it)."""

from __future__ import annotations

from collections.abc import Sequence

from smalab.hardware import protocol as p
from smalab.hardware.driver import Fault


def latched_faults(
    state: p.BoardState, chans: Sequence[p.Channel | None], armed: bool, reset_refused: bool
) -> set[Fault]:
    """The faults of a sample with board state `state` and the wires' channels `chans` (None: a
    channel the sample lacks, the driver's COMMS). A refused RESET reads as BOARD_OVERTEMP (the
    board refuses while a channel is hot or faulted); the board unarmed when it should be armed
    is COMMS (it was reset or re-powered and lost its configuration)."""
    faults: set[Fault] = set()
    if reset_refused:
        faults.add(Fault.BOARD_OVERTEMP)
    if state & p.BoardState.WATCHDOG_TRIPPED:
        faults.add(Fault.WATCHDOG)
    if state & p.BoardState.OVERTEMP_TRIPPED:
        faults.add(Fault.BOARD_OVERTEMP)
    for c in chans:
        if c is None or not c.rtd_fault:
            continue
        if c.rtd_fault & p.RTD_HIGH_THRESHOLD:
            faults.add(Fault.SENSOR_OPEN)
        elif c.rtd_fault & p.RTD_LOW_THRESHOLD:
            faults.add(Fault.SENSOR_SHORT)
        else:
            faults.add(Fault.SENSOR_FAULT)
    sensor_named = faults & {Fault.SENSOR_OPEN, Fault.SENSOR_SHORT, Fault.SENSOR_FAULT}
    if state & p.BoardState.SENSOR_TRIPPED and not sensor_named:
        faults.add(Fault.SENSOR_FAULT)  # latched by a fault since gone, or on another channel
    if armed and not state & p.BoardState.ARMED:
        faults.add(Fault.COMMS)  # the board lost its configuration: it was reset or re-powered
    return faults
