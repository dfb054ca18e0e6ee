"""A fake of Debian's comedi SWIG module (`python3-comedilib`) at the driver's boundary.

Every `comedi_*` call is recorded as `(name, *args)` in `calls`, in order. Return values
follow the real bindings (checked against /usr/lib/python3/dist-packages/comedi/comedi.py):
`comedi_open` gives a device handle or None; `comedi_data_read` gives `[ret, data]`;
`comedi_get_range` a range object (`min`, `max`, `unit`) or None; `comedi_get_maxdata` 0 on
error; everything else an int, -1 on error. `comedi_to_phys` follows comedilib's default
out-of-range behaviour (COMEDI_OOR_NAN: NaN at 0 and at maxdata).

Scripting: `fail` maps a function name to how many of its next calls return the error value;
`ai_raw` / `counter_raw` map (subdevice, channel) to the raw sample returned. The layout is the
s626's (see hardware/s626_driver.py). The struct helpers (`comedi_insn_struct`, `lsampl_array`,
`cr_pack`) are plain data and are not recorded.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

# Values of the real module's constants (checked by tests/test_s626_driver.py when installed).
COMEDI_SUBD_AI = 1
COMEDI_SUBD_AO = 2
COMEDI_SUBD_DIO = 5
COMEDI_SUBD_COUNTER = 6
COMEDI_INPUT = 0
COMEDI_OUTPUT = 1
AREF_GROUND = 0
AREF_COMMON = 1
AREF_DIFF = 2
AREF_OTHER = 3
INSN_CONFIG = 201326595
UNIT_volt = 0

S626_SUBDEVICE_TYPES = {
    0: COMEDI_SUBD_AI,
    1: COMEDI_SUBD_AO,
    2: COMEDI_SUBD_DIO,
    3: COMEDI_SUBD_DIO,
    4: COMEDI_SUBD_DIO,
    5: COMEDI_SUBD_COUNTER,
}
S626_MAXDATA = {0: 0x3FFF, 1: 0x3FFF, 2: 1, 3: 1, 4: 1, 5: 0xFFFFFF}
S626_N_CHANNELS = {0: 16, 1: 4, 2: 16, 3: 16, 4: 16, 5: 6}

DEVICE = "<comedi_t /dev/comedi0>"


@dataclass(frozen=True)
class FakeRange:
    min: float
    max: float
    unit: int = UNIT_volt


S626_AI_RANGES = (FakeRange(-5.0, 5.0), FakeRange(-10.0, 10.0))


class FakeLsamplArray(list[int]):
    def __init__(self, nelements: int) -> None:
        super().__init__([0] * nelements)

    def cast(self) -> FakeLsamplArray:
        return self


@dataclass
class FakeInsn:
    insn: int = 0
    n: int = 0
    data: Any = None
    subdev: int = 0
    chanspec: int = 0


def cr_pack(chan: int, rng: int, aref: int) -> int:
    return ((aref & 0x3) << 24) | ((rng & 0xFF) << 16) | (chan & 0xFFFF)


@dataclass
class FakeComedi:
    driver_name: str = "s626"
    ai_raw: dict[tuple[int, int], int] = field(default_factory=dict)
    counter_raw: dict[tuple[int, int], int] = field(default_factory=dict)
    fail: dict[str, int] = field(default_factory=dict)
    errno: int = 5
    calls: list[tuple[Any, ...]] = field(default_factory=list)

    COMEDI_SUBD_AI = COMEDI_SUBD_AI
    COMEDI_SUBD_AO = COMEDI_SUBD_AO
    COMEDI_SUBD_DIO = COMEDI_SUBD_DIO
    COMEDI_SUBD_COUNTER = COMEDI_SUBD_COUNTER
    COMEDI_INPUT = COMEDI_INPUT
    COMEDI_OUTPUT = COMEDI_OUTPUT
    AREF_GROUND = AREF_GROUND
    AREF_COMMON = AREF_COMMON
    AREF_DIFF = AREF_DIFF
    AREF_OTHER = AREF_OTHER
    INSN_CONFIG = INSN_CONFIG
    UNIT_volt = UNIT_volt

    def _failing(self, name: str) -> bool:
        left = self.fail.get(name, 0)
        if left > 0:
            self.fail[name] = left - 1
            return True
        return False

    def take(self) -> list[tuple[Any, ...]]:
        """The calls so far, and forget them."""
        out, self.calls = self.calls, []
        return out

    # struct helpers (not recorded)
    def comedi_insn_struct(self) -> FakeInsn:
        return FakeInsn()

    def lsampl_array(self, nelements: int) -> FakeLsamplArray:
        return FakeLsamplArray(nelements)

    def cr_pack(self, chan: int, rng: int, aref: int) -> int:
        return cr_pack(chan, rng, aref)

    # the library, with the real wrappers' parameter names
    def comedi_open(self, fn: str) -> Any:
        self.calls.append(("comedi_open", fn))
        return None if self._failing("comedi_open") else DEVICE

    def comedi_close(self, it: Any) -> int:
        self.calls.append(("comedi_close", it))
        return -1 if self._failing("comedi_close") else 0

    def comedi_errno(self) -> int:
        self.calls.append(("comedi_errno",))
        return self.errno

    def comedi_strerror(self, errnum: int) -> str:
        self.calls.append(("comedi_strerror", errnum))
        return "Input/output error" if errnum == 5 else f"error {errnum}"

    def comedi_get_driver_name(self, it: Any) -> str | None:
        self.calls.append(("comedi_get_driver_name", it))
        return None if self._failing("comedi_get_driver_name") else self.driver_name

    def comedi_get_subdevice_type(self, it: Any, subdevice: int) -> int:
        self.calls.append(("comedi_get_subdevice_type", it, subdevice))
        if self._failing("comedi_get_subdevice_type"):
            return -1
        return S626_SUBDEVICE_TYPES.get(subdevice, -1)

    def comedi_get_range(self, it: Any, subdevice: int, chan: int, range: int) -> FakeRange | None:
        self.calls.append(("comedi_get_range", it, subdevice, chan, range))
        if self._failing("comedi_get_range") or subdevice != 0 or not 0 <= range < len(S626_AI_RANGES):
            return None
        if not 0 <= chan < S626_N_CHANNELS[0]:
            return None
        return S626_AI_RANGES[range]

    def comedi_get_maxdata(self, it: Any, subdevice: int, chan: int) -> int:
        self.calls.append(("comedi_get_maxdata", it, subdevice, chan))
        if self._failing("comedi_get_maxdata") or not 0 <= chan < S626_N_CHANNELS.get(subdevice, 0):
            return 0
        return S626_MAXDATA[subdevice]

    def comedi_to_phys(self, data: int, rng: FakeRange, maxdata: int) -> float:
        self.calls.append(("comedi_to_phys", data, rng, maxdata))
        if data <= 0 or data >= maxdata:
            return math.nan
        return rng.min + (rng.max - rng.min) * data / maxdata

    def comedi_data_read(self, it: Any, subd: int, chan: int, range: int, aref: int) -> list[int]:
        self.calls.append(("comedi_data_read", it, subd, chan, range, aref))
        if self._failing("comedi_data_read"):
            return [-1, 0]
        if S626_SUBDEVICE_TYPES.get(subd) == COMEDI_SUBD_COUNTER:
            return [1, self.counter_raw.get((subd, chan), 0)]
        return [1, self.ai_raw.get((subd, chan), 0x2000)]

    def comedi_dio_config(self, it: Any, subd: int, chan: int, dir: int) -> int:
        self.calls.append(("comedi_dio_config", it, subd, chan, dir))
        return -1 if self._failing("comedi_dio_config") else 1

    def comedi_dio_write(self, it: Any, subd: int, chan: int, bit: int) -> int:
        self.calls.append(("comedi_dio_write", it, subd, chan, bit))
        return -1 if self._failing("comedi_dio_write") else 1

    def comedi_do_insn(self, it: Any, insn: FakeInsn) -> int:
        # record a snapshot: the driver's struct is rebuilt per call
        self.calls.append(
            ("comedi_do_insn", it, FakeInsn(insn.insn, insn.n, list(insn.data), insn.subdev, insn.chanspec))
        )
        return -1 if self._failing("comedi_do_insn") else 1


# The functions the driver calls, for the signature check against the real module.
USED = (
    "comedi_open",
    "comedi_close",
    "comedi_errno",
    "comedi_strerror",
    "comedi_get_driver_name",
    "comedi_get_subdevice_type",
    "comedi_get_range",
    "comedi_get_maxdata",
    "comedi_to_phys",
    "comedi_data_read",
    "comedi_dio_config",
    "comedi_dio_write",
    "comedi_do_insn",
    "cr_pack",
)
