"""The Sensoray 626's encoder counters through comedi: arm one, read one as signed counts.

Shared by the wires' strain encoders and a cannula's joint encoders (`S626Config.joint_encoders`,
a rig file's `[[joint]]` encoder_channel) in `hardware/s626_driver.py`. The s626 counters are
24-bit (maxdata 0xffffff): a raw value at or above half the modulus is a negative count.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


def arm_counter(lib: Any, dev: Any, sub: int, chan: int, who: str, errstr: Callable[[], str]) -> int:
    """Configure the counter (preload 0) and return its maxdata; RuntimeError naming `who`."""
    maxdata = int(lib.comedi_get_maxdata(dev, sub, chan))
    if maxdata <= 0:
        raise RuntimeError(f"{who}: comedi_get_maxdata(subdevice {sub}, channel {chan}) failed: {errstr()}")
    # The s626 counters must be configured before they are read; its INSN_CONFIG takes
    # data[0] as the preload value (not an INSN_CONFIG_* id), n = 1. Preload 0 also passes
    # the comedi core's length check (0 is INSN_CONFIG_DIO_INPUT, which wants n == 1).
    data = lib.lsampl_array(1)
    data[0] = 0
    insn = lib.comedi_insn_struct()
    insn.insn = lib.INSN_CONFIG
    insn.n = 1
    insn.data = data.cast()
    insn.subdev = sub
    insn.chanspec = lib.cr_pack(chan, 0, lib.AREF_OTHER)
    if int(lib.comedi_do_insn(dev, insn)) < 0:
        raise RuntimeError(f"{who}: configuring counter subdevice {sub} channel {chan} failed: {errstr()}")
    return maxdata


def read_counter(lib: Any, dev: Any, sub: int, chan: int, maxdata: int) -> int | None:
    """The counter as signed counts, or None where comedi failed (the caller latches COMMS)."""
    try:
        ret, raw = lib.comedi_data_read(dev, sub, chan, 0, lib.AREF_OTHER)
        ret, raw = int(ret), int(raw)
    except Exception:
        return None
    if ret < 0:
        return None
    modulus = maxdata + 1  # 2**24 on the s626
    raw &= modulus - 1
    return raw - modulus if raw >= modulus // 2 else raw
