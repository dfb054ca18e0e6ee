"""The serial board's settings (a rig file's `[serial]` and the joints' `encoder_channel`),
checked as they are built; the driver (`hardware/serial_driver.py`) sends the board's part
(watchdog, trip, armed) in CONFIG at open (docs/protocol.md)."""

from __future__ import annotations

from dataclasses import dataclass

from smalab.hardware import protocol as p


@dataclass(frozen=True)
class SerialConfig:
    device: str
    channels: tuple[int, ...] = (0,)  # the board channel of each wire
    # Each joint's encoder: the board channel whose encoder field it is; None: no encoder (a camera).
    joint_channels: tuple[int | None, ...] = ()
    wire_encoders: bool = True  # each wire's channel encoder is its strain encoder (a rig's has_encoder)
    baud: int = 460_800  # ignored by USB CDC boards
    watchdog_ms: int = 50
    trip_C: float = 95.0  # the board's own over-temperature trip, °C
    armed: bool = True  # False: the dry run, the board holds every output off
    comms_timeout_ms: float = 100.0  # no SAMPLE this long: Fault.COMMS
    answer_timeout_s: float = 1.0  # per try, for HELLO / CONFIG / RESET at open

    def __post_init__(self) -> None:
        if not self.device:
            raise ValueError("serial device must be given (for example /dev/ttyACM0)")
        if not self.channels or len(set(self.channels)) != len(self.channels):
            raise ValueError(f"serial channels must be distinct, got {list(self.channels)}")
        if any(not 0 <= c < p.MAX_CHANNELS for c in self.channels):
            raise ValueError(f"serial channels must be 0..{p.MAX_CHANNELS - 1}, got {list(self.channels)}")
        joints = [c for c in self.joint_channels if c is not None]
        if len(set(joints)) != len(joints) or any(not 0 <= c < p.MAX_CHANNELS for c in joints):
            raise ValueError(
                f"serial joint encoder channels must be distinct and 0..{p.MAX_CHANNELS - 1}, "
                f"got {list(self.joint_channels)}"
            )
        if not 5 <= self.watchdog_ms <= 1000:
            raise ValueError(f"board watchdog_ms must be 5..1000, got {self.watchdog_ms}")
        if not 0 < self.trip_C <= 120.0:
            raise ValueError(f"board trip_C must be in (0, 120] °C, got {self.trip_C}")
        if not self.comms_timeout_ms > 0:
            raise ValueError(f"comms_timeout_ms must be > 0, got {self.comms_timeout_ms}")
