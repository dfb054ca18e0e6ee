"""What the instrument refuses, by kind, with no HTTP in it: the API maps each kind
to its status in one place (`smalab.backend.api.errors`), the CLI to its message."""

from __future__ import annotations


class InstrumentError(Exception):
    """A request the instrument refuses; the message says why in words."""


class NotFound(InstrumentError):
    """No such trajectory, run, calibration version or file."""


class Conflict(InstrumentError):
    """Not now: the rig is tripped, the run has ended, storage is full, ..."""


class Invalid(InstrumentError):
    """The request itself is wrong: a trajectory that does not fit the rig, a bad plan."""


class Unavailable(InstrumentError):
    """The control loop is not running."""
