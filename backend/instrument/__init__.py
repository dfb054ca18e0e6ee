"""The instrument, in small parts (docs/architecture.md):

- `link`: the loop process, spawned, supervised and spoken to;
- `recorder`: the active run's file; finishing runs off the pump's path;
- `runs`: the run queue; `programs`: a run's per-wire programs;
- `gains`: requested and applied gains, every change in the run's file;
- `calibration`: the rig's calibration versions, identification and fits;
- `tables`: run files read back as tables;
- `pump`: events and telemetry rows in, recorded, then handed on; `dispatch`: each event by kind;
- `health`: what the backend knows of the loop, and the health built from it;
- `core`: the Instrument, wiring them together around the pump.
"""

from smalab.backend.instrument.core import Instrument
from smalab.backend.instrument.health import LoopView
from smalab.backend.instrument.listeners import Listener, Notification, Telemetry
from smalab.backend.instrument.programs import WireProgram

__all__ = ["Instrument", "Listener", "LoopView", "Notification", "Telemetry", "WireProgram"]
