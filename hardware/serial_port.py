"""The serial port under the serial board's driver: the part of pyserial it uses (a fake
in tests), and opening the real one without ever blocking the loop's tick."""

from __future__ import annotations

from typing import Protocol

from smalab.hardware.serial_config import SerialConfig


class Port(Protocol):
    """The part of `serial.Serial` the driver uses (a fake in tests)."""

    @property
    def in_waiting(self) -> int: ...

    def read(self, size: int = 1) -> bytes: ...

    def write(self, data: bytes, /) -> int | None: ...

    def reset_input_buffer(self) -> None: ...

    def close(self) -> None: ...


class BoardError(RuntimeError):
    """The board did not answer as protocol v1 says (raised by open)."""


def open_pyserial(cfg: SerialConfig) -> Port:
    """The port `cfg.device` names, opened exclusively, non-blocking both ways; `BoardError` if not."""
    import serial  # pyserial, imported when this driver is chosen

    try:
        # timeout=0 / write_timeout=0: never block the loop's tick. exclusive: a lock (flock) that a
        # second SMA Lab, or any program opening the port exclusively, cannot take while we hold it.
        port: Port = serial.Serial(cfg.device, cfg.baud, timeout=0, write_timeout=0, exclusive=True)
    except (serial.SerialException, OSError) as exc:
        if "exclusively lock" in str(exc):
            raise BoardError(
                f"cannot open {cfg.device}: another program has it open (SMA Lab opens its board "
                f"exclusively; is another smalab serve on it?): {exc}"
            ) from exc
        raise BoardError(f"cannot open {cfg.device}: {exc}") from exc
    return port
