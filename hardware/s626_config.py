"""Where each wire's relay, RTD and encoder sit on a Sensoray 626, and the joints' encoders
(built from a rig file's `[s626]`, `[[wires]]` and `[[joint]]`), checked as they are built.

Per wire: one DIO line switches the wire's solid-state relay, one analog input
reads the RTD conditioner's voltage (°C = offset_C + slope_C_per_V * V), and
optionally one counter channel reads the wire's rotary encoder. A cannula's
joints read their angle encoders on the counters `S626Config.joint_encoders` names.

Layout of the comedi `s626` kernel driver (drivers/comedi/drivers/s626.c):
subdevice 0 analog input (16 differential channels, 14-bit, maxdata 0x3fff;
range 0 = ±5 V, range 1 = ±10 V), 1 analog output, 2/3/4 digital I/O (16
channels each), 5 encoder counters (6 channels, 24-bit, maxdata 0xffffff).
The driver (`hardware/s626_driver.py`) checks the card has these at open.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

# comedi's analog references (comedi.h): AREF_GROUND, AREF_COMMON, AREF_DIFF, AREF_OTHER.
_AREFS = (0, 1, 2, 3)
AREF_DIFF = 2


def _check_index(where: str, name: str, value: object) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ValueError(f"{where}: {name} must be an integer >= 0, got {value!r}")


@dataclass(frozen=True)
class S626Wire:
    """Where one wire's relay, RTD and encoder are connected on the card."""

    offset_C: float  # T_C = offset_C + slope_C_per_V * volts: the RTD conditioner's calibration
    slope_C_per_V: float
    ssr_channel: int = 0
    ssr_subdevice: int = 2  # s626: 2, 3 or 4 (DIO groups A, B, C)
    rtd_channel: int = 0
    rtd_subdevice: int = 0  # s626: 0 (analog input)
    rtd_range: int = 0  # s626: 0 = ±5 V, 1 = ±10 V
    rtd_aref: int = AREF_DIFF  # the s626 inputs are differential
    encoder_channel: int | None = None  # s626: 0..5; None: no encoder on this wire
    encoder_subdevice: int | None = None  # s626: 5 (counters); None with encoder_channel set means 5

    def validate(self, where: str) -> None:
        for name in ("ssr_channel", "ssr_subdevice", "rtd_channel", "rtd_subdevice", "rtd_range"):
            _check_index(where, name, getattr(self, name))
        if self.rtd_aref not in _AREFS or isinstance(self.rtd_aref, bool):
            raise ValueError(
                f"{where}: rtd_aref must be one of {_AREFS} (AREF_GROUND, AREF_COMMON, AREF_DIFF, "
                f"AREF_OTHER), got {self.rtd_aref!r}"
            )
        for name in ("offset_C", "slope_C_per_V"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
                raise ValueError(f"{where}: {name} must be a finite number, got {value!r}")
        if self.slope_C_per_V == 0:
            raise ValueError(f"{where}: slope_C_per_V must not be 0 (the reading would never change)")
        if self.encoder_channel is None:
            if self.encoder_subdevice is not None:
                raise ValueError(f"{where}: encoder_subdevice is set but encoder_channel is None")
        else:
            _check_index(where, "encoder_channel", self.encoder_channel)
            if self.encoder_subdevice is not None:
                _check_index(where, "encoder_subdevice", self.encoder_subdevice)

    @property
    def encoder(self) -> tuple[int, int] | None:
        """(subdevice, channel) of the encoder's counter, or None."""
        if self.encoder_channel is None:
            return None
        sub = 5 if self.encoder_subdevice is None else self.encoder_subdevice
        return (sub, self.encoder_channel)


@dataclass(frozen=True)
class S626Config:
    """The card and the wires on it. `active_high`: the DIO bit value 1 turns a relay on."""

    wires: tuple[S626Wire, ...]
    device: str = "/dev/comedi0"
    active_high: bool = True
    rtd_every_n_reads: int = 10  # read the analog inputs on every Nth read() (10: 50 Hz at 500 Hz)
    # Each joint's angle encoder: (counter subdevice, channel), or None (a camera); () without joints.
    joint_encoders: tuple[tuple[int, int] | None, ...] = ()

    def __post_init__(self) -> None:
        if isinstance(self.wires, list):
            object.__setattr__(self, "wires", tuple(self.wires))
        joints = tuple(None if k is None else tuple(k) for k in self.joint_encoders)
        object.__setattr__(self, "joint_encoders", joints)
        if not isinstance(self.wires, tuple) or not self.wires:
            raise ValueError("S626Config: wires must be a non-empty tuple of S626Wire")
        if not isinstance(self.device, str) or not self.device:
            raise ValueError(f"S626Config: device must be a non-empty path, got {self.device!r}")
        if not isinstance(self.active_high, bool):
            raise ValueError(f"S626Config: active_high must be True or False, got {self.active_high!r}")
        n = self.rtd_every_n_reads
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ValueError(f"S626Config: rtd_every_n_reads must be an integer >= 1, got {n!r}")
        ssr: dict[tuple[int, int], int] = {}
        rtd: dict[tuple[int, int], int] = {}
        enc: dict[tuple[int, int], int] = {}
        for i, w in enumerate(self.wires):
            where = f"S626Config wire {i}"
            if not isinstance(w, S626Wire):
                raise ValueError(f"{where}: expected an S626Wire, got {type(w).__name__}")
            w.validate(where)
            for kind, seen, key in (
                ("SSR output", ssr, (w.ssr_subdevice, w.ssr_channel)),
                ("RTD input", rtd, (w.rtd_subdevice, w.rtd_channel)),
                ("encoder counter", enc, w.encoder),
            ):
                if key is None:
                    continue
                if key in seen:
                    raise ValueError(
                        f"{where}: {kind} subdevice {key[0]} channel {key[1]} is already used by "
                        f"wire {seen[key]}"
                    )
                seen[key] = i
        for j, key in enumerate(self.joint_encoders):
            if key is None:
                continue
            for name, v in zip(("subdevice", "channel"), key, strict=True):
                _check_index(f"S626Config joint {j}", f"encoder {name}", v)
            if key in enc:
                owner = f"wire {enc[key]}" if enc[key] >= 0 else f"joint {-enc[key] - 1}"
                raise ValueError(
                    f"S626Config joint {j}: encoder counter subdevice {key[0]} channel {key[1]} is "
                    f"already used by {owner}"
                )
            enc[key] = -j - 1
        dio_subs = {k[0] for k in ssr}
        clash = dio_subs & ({k[0] for k in rtd} | {k[0] for k in enc})
        if clash:
            raise ValueError(
                f"S626Config: subdevice {sorted(clash)[0]} is used both for SSR outputs and for inputs"
            )
