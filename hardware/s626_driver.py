"""The Sensoray 626 PCI card through comedi (Debian's `python3-comedilib`).

Per wire: one DIO line switches the wire's solid-state relay, one analog input
reads the RTD conditioner's voltage (°C = offset_C + slope_C_per_V * V), and
optionally one counter channel reads the wire's rotary encoder. A cannula's
joints (a rig file's `[[joint]]`) read their angle encoders on the counters
`S626Config.joint_encoders` names: `Reading.joint_counts`, one per joint.
Where each is wired, and the card's layout: `hardware/s626_config.py`; the
counters' comedi calls: `hardware/s626_counters.py`.

Timing. The loop calls `read()` every 2 ms. An RTD conditioner settles far
slower than that, and one s626 analog read costs tens of microseconds (settle
plus two conversions in the kernel), so the analog inputs are read only on
every `rtd_every_n_reads`-th call (default 10: 50 Hz at a 500 Hz loop) and the
temperatures are held in between; `Reading.conversion` counts the sweeps that
produced new temperatures. The counters are cheap (two register reads) and are
read on every call.

Faults. A sample at the top of the range (raw == maxdata) is `SENSOR_OPEN`, at
the bottom (raw == 0) `SENSOR_SHORT`; the temperature reported then is that of
the range's edge. Any comedi call that fails (negative return, or an exception
from the bindings) latches `Fault.COMMS` until `reset_watchdog()`; a failed
output write also makes the outputs unknown, so every output is switched off
at once and kept off while the fault is latched.

`comedi` is imported only in `open()` (`hardware/comedi_bindings.py`), so this module
imports anywhere.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from smalab.hardware.comedi_bindings import import_comedi
from smalab.hardware.driver import Fault, Reading
from smalab.hardware.registry import DriverSetup
from smalab.hardware.s626_config import S626Config, S626Wire
from smalab.hardware.s626_counters import arm_counter, read_counter

if TYPE_CHECKING:
    from smalab.hardware.driver import Driver

# S626Config and S626Wire stay importable from here: the loop's config (backend/loop/) imports them so.
__all__ = ["S626Config", "S626Driver", "S626Wire", "from_setup"]

log = logging.getLogger(__name__)


class S626Driver:
    """A `Driver` for the Sensoray 626 through comedi. See the module docstring."""

    name = "s626"

    def __init__(self, config: S626Config, watchdog_ms: float = 50.0, lib: Any | None = None) -> None:
        self.config = config
        self.n_channels = len(config.wires)
        self.watchdog_ms = watchdog_ms  # what the loop's own stall trip uses; the 626 has no usable one
        self.last_error: str | None = None
        self._given_lib = lib
        self._lib: Any = None
        self._dev: Any = None
        n = self.n_channels
        self._ranges: list[Any] = [None] * n
        self._ai_maxdata: list[int] = [0] * n
        self._enc_maxdata: list[int] = [0] * n
        self._state: list[bool | None] = [None] * n  # what each relay was last set to; None: unknown
        self._T: list[float] = [math.nan] * n
        self._counts: list[int] = [0] * n
        self._sensor_faults: frozenset[Fault] = frozenset()
        self._conversion = 0
        self._calls = 0
        self._comms = False
        self._has_encoders = any(w.encoder is not None for w in config.wires)
        self._joint_maxdata: list[int] = [0] * len(config.joint_encoders)
        self._joint_counts: list[int] = [0] * len(config.joint_encoders)

    # -- helpers ----------------------------------------------------------------------------------

    def _level(self, on: bool) -> int:
        return 1 if on == self.config.active_high else 0

    def _errstr(self) -> str:
        try:
            return str(self._lib.comedi_strerror(self._lib.comedi_errno()))
        except Exception as exc:  # the error text is a nicety; never let it mask the error
            return f"(no error text: {exc!r})"

    def _latch_comms(self, what: str) -> None:
        if not self._comms:
            self.last_error = f"{what} failed: {self._errstr()}"
            log.error("s626: %s; outputs forced off, Fault.COMMS latched", self.last_error)
        self._comms = True

    def _dio_write(self, i: int, on: bool) -> bool:
        w = self.config.wires[i]
        level = self._level(on)
        try:
            ret = int(self._lib.comedi_dio_write(self._dev, w.ssr_subdevice, w.ssr_channel, level))
        except Exception:
            ret = -1
        if ret < 0:
            self._state[i] = None
            self._latch_comms(
                f"comedi_dio_write(subdevice {w.ssr_subdevice}, channel {w.ssr_channel}, {level})"
            )
            return False
        self._state[i] = on
        return True

    def _all_off(self) -> None:
        """Best effort: try every output, whatever happened to the others."""
        for i in range(self.n_channels):
            self._dio_write(i, False)

    def _require_open(self) -> None:
        if self._dev is None:
            raise RuntimeError("S626Driver is not open")

    # -- Driver -----------------------------------------------------------------------------------

    def open(self) -> None:
        """Open the card, check it is a 626 laid out as configured, read each input's range,
        arm the encoders (preload 0) and switch every relay off."""
        if self._dev is not None:
            raise RuntimeError("S626Driver is already open")
        lib = self._given_lib if self._given_lib is not None else import_comedi()
        self._lib = lib
        cfg = self.config
        dev = lib.comedi_open(cfg.device)
        if dev is None:
            raise RuntimeError(f"comedi_open({cfg.device!r}) failed: {self._errstr()}")
        self._dev = dev
        try:
            self._setup(lib, dev)
        except BaseException:
            for i in range(self.n_channels):
                try:
                    w = cfg.wires[i]
                    lib.comedi_dio_write(dev, w.ssr_subdevice, w.ssr_channel, self._level(False))
                except Exception:
                    log.exception("s626: switching output %d off after a failed open", i)
            try:
                lib.comedi_close(dev)
            finally:
                self._dev = None
            raise

    def _setup(self, lib: Any, dev: Any) -> None:
        cfg = self.config
        driver = lib.comedi_get_driver_name(dev)
        if driver != "s626":
            raise RuntimeError(f"{cfg.device} is driven by comedi driver {driver!r}, not 's626'")
        wanted: dict[int, tuple[int, str]] = {}
        for w in cfg.wires:
            wanted[w.ssr_subdevice] = (int(lib.COMEDI_SUBD_DIO), "digital I/O")
            wanted[w.rtd_subdevice] = (int(lib.COMEDI_SUBD_AI), "analog input")
            if w.encoder is not None:
                wanted[w.encoder[0]] = (int(lib.COMEDI_SUBD_COUNTER), "counter")
        for key in cfg.joint_encoders:
            if key is not None:
                wanted[key[0]] = (int(lib.COMEDI_SUBD_COUNTER), "counter")
        for sub in sorted(wanted):
            kind, label = wanted[sub]
            got = int(lib.comedi_get_subdevice_type(dev, sub))
            if got != kind:
                raise RuntimeError(
                    f"{cfg.device}: subdevice {sub} has comedi type {got}, expected {label} ({kind})"
                )
        for i, w in enumerate(cfg.wires):
            rng = lib.comedi_get_range(dev, w.rtd_subdevice, w.rtd_channel, w.rtd_range)
            if rng is None:
                raise RuntimeError(
                    f"wire {i}: comedi_get_range(subdevice {w.rtd_subdevice}, channel {w.rtd_channel}, "
                    f"range {w.rtd_range}) failed: {self._errstr()}"
                )
            maxdata = int(lib.comedi_get_maxdata(dev, w.rtd_subdevice, w.rtd_channel))
            if maxdata <= 0:
                raise RuntimeError(
                    f"wire {i}: comedi_get_maxdata(subdevice {w.rtd_subdevice}, channel {w.rtd_channel}) "
                    f"failed: {self._errstr()}"
                )
            self._ranges[i] = rng
            self._ai_maxdata[i] = maxdata
            if w.encoder is not None:
                self._enc_maxdata[i] = arm_counter(lib, dev, *w.encoder, f"wire {i}", self._errstr)
        for j, key in enumerate(cfg.joint_encoders):
            if key is not None:
                self._joint_maxdata[j] = arm_counter(lib, dev, *key, f"joint {j}", self._errstr)
        # s626: configuring a line writes the group's direction mask to its output register (its
        # output lines read bit 1 for the microseconds until the writes below), so configure every
        # line first and only then set each one off.
        for i, w in enumerate(cfg.wires):
            if int(lib.comedi_dio_config(dev, w.ssr_subdevice, w.ssr_channel, lib.COMEDI_OUTPUT)) < 0:
                raise RuntimeError(
                    f"wire {i}: comedi_dio_config(subdevice {w.ssr_subdevice}, channel {w.ssr_channel}, "
                    f"COMEDI_OUTPUT) failed: {self._errstr()}"
                )
        for i, w in enumerate(cfg.wires):
            if int(lib.comedi_dio_write(dev, w.ssr_subdevice, w.ssr_channel, self._level(False))) < 0:
                raise RuntimeError(f"wire {i}: switching the relay off failed: {self._errstr()}")
            self._state[i] = False
        self._calls = 0

    def close(self) -> None:
        """Every output off (each one tried, whatever the others do), then release the device."""
        if self._dev is None:
            return
        try:
            self._all_off()
        finally:
            try:
                self._lib.comedi_close(self._dev)
            finally:
                self._dev = None

    def _convert(self) -> None:
        lib, dev = self._lib, self._dev
        T = list(self._T)
        faults: set[Fault] = set()
        ok = True
        for i, w in enumerate(self.config.wires):
            try:
                ret, raw = lib.comedi_data_read(dev, w.rtd_subdevice, w.rtd_channel, w.rtd_range, w.rtd_aref)
                ret, raw = int(ret), int(raw)
            except Exception:
                ret, raw = -1, 0
            if ret < 0:
                ok = False
                self._latch_comms(f"comedi_data_read(subdevice {w.rtd_subdevice}, channel {w.rtd_channel})")
                continue
            rng, maxdata = self._ranges[i], self._ai_maxdata[i]
            if raw >= maxdata:
                faults.add(Fault.SENSOR_OPEN)
                volts = float(rng.max)
            elif raw <= 0:
                faults.add(Fault.SENSOR_SHORT)
                volts = float(rng.min)
            else:
                try:
                    volts = float(lib.comedi_to_phys(raw, rng, maxdata))
                except Exception:
                    volts = math.nan  # a NaN temperature reads as SENSOR_OPEN (see Reading)
            T[i] = w.offset_C + w.slope_C_per_V * volts
        if ok:  # a sweep with a failed channel is dropped whole: the last good one is held
            self._T = T
            self._sensor_faults = frozenset(faults)
            self._conversion += 1

    def _read_counter(self, key: tuple[int, int], maxdata: int, held: int) -> int:
        """The counter's signed counts; where comedi fails, COMMS latches and `held` is kept."""
        counts = read_counter(self._lib, self._dev, *key, maxdata)
        if counts is None:
            self._latch_comms(f"comedi_data_read(counter subdevice {key[0]}, channel {key[1]})")
            return held
        return counts

    def _read_counters(self) -> None:
        for i, w in enumerate(self.config.wires):
            if w.encoder is not None:
                self._counts[i] = self._read_counter(w.encoder, self._enc_maxdata[i], self._counts[i])

    def _read_joint_counters(self) -> None:
        for j, key in enumerate(self.config.joint_encoders):
            if key is not None:
                self._joint_counts[j] = self._read_counter(key, self._joint_maxdata[j], self._joint_counts[j])

    def read(self) -> Reading:
        """The temperatures of the latest analog sweep (taken now on every Nth call), the encoder
        counts as signed integers (0 for wires without an encoder), each joint's encoder counts
        (0 for a joint without one; read every call, like the wires'), and the faults."""
        self._require_open()
        if self._calls % self.config.rtd_every_n_reads == 0:
            self._convert()
        self._calls += 1
        if self._has_encoders:
            self._read_counters()
        self._read_joint_counters()
        faults = (self._sensor_faults | {Fault.COMMS}) if self._comms else self._sensor_faults
        return Reading(
            T_C=tuple(self._T),
            conversion=self._conversion,
            encoder_counts=tuple(self._counts) if self._has_encoders else None,
            joint_counts=tuple(self._joint_counts) if self.config.joint_encoders else None,
            faults=faults,
        )

    def write(self, outputs: Sequence[bool]) -> None:
        """Switch the relays whose state changes (one comedi_dio_write each; none if nothing
        changes). A failed write switches every output off and latches Fault.COMMS; while it is
        latched, every output is held off."""
        if len(outputs) != self.n_channels:
            raise ValueError(f"{len(outputs)} outputs for {self.n_channels} channels")
        self._require_open()
        for i, out in enumerate(outputs):
            on = bool(out) and not self._comms
            if self._state[i] == on:
                continue
            if not self._dio_write(i, on):
                self._all_off()
                return

    def kick(self) -> None:
        """Nothing to feed. The 626 has an on-board watchdog timer, but comedi's s626 driver
        disables it at attach and offers no way to arm or kick it. So nothing on the card turns
        the relays off if this process stalls: the layers here are the loop's own stall trip
        (a tick later than `watchdog_ms`) and the loop process's death handler (the outputs off via
        `close()`); the relays' own wiring (e.g. a hardware timer relay) is the only layer
        independent of the host."""

    def reset_watchdog(self) -> None:
        """The operator's reset: clear a latched Fault.COMMS (it latches again at the next failure).
        Outputs left unknown by the failure are rewritten at the next `write`."""
        self._comms = False


if TYPE_CHECKING:

    def _is_a_driver(d: S626Driver) -> Driver:  # mypy checks S626Driver against the protocol
        return d


def from_setup(setup: DriverSetup) -> S626Driver:
    """The entry point `s626` (smalab.hardware.registry): the card of the rig file's [s626]."""
    if not isinstance(setup.config, S626Config):
        raise ValueError("driver s626 without its configuration")
    return S626Driver(setup.config, watchdog_ms=setup.watchdog_ms)
