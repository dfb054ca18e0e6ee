"""The simulated driver: the sim rig behind the `Driver` interface.

The rig advances one tick per `write`, lazily: switch states are buffered and
the rig is advanced a whole RTD conversion interval at a time (the reading
only changes at conversions, and `sim.rig.advance` gives the same result for
any block size). Its watchdog acts like a board's: kicked later than
`watchdog_ms` after the previous kick, it latches the outputs off and reports
`Fault.WATCHDOG` until reset. Its clock is the simulated rig's own by
default: the simulated time only moves as ticks are written, so a loop that
falls behind slows the simulated clock (the loop says so in its health) and
is not a fault; tests pass a `clock` to exercise the watchdog.

On a rig with joints (`RigParams.joints`, a rig file's `[[joint]]`) each
joint's two wires keep their thermal model and RTDs, and every BALANCE_S the
joint is balanced from their true temperatures as `sim/joint_plant.py` does
(the hysteretic wires coupled by the moment balance, sim/joint_model.py); the
joint's encoder reads its true angle in whole counts (`Reading.joint_counts`),
updated each BALANCE_S.
A rig without joints is simulated exactly as before.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np

from smalab.hardware.driver import Fault, Reading
from smalab.hardware.registry import DriverSetup
from smalab.sim import joint_model
from smalab.sim.joint_model import JointParams, JointState
from smalab.sim.joint_plant import balance_block
from smalab.sim.params import RigParams
from smalab.sim.rig import SimRig, conversion_ticks, encoder_counts

# A joint whose wires are off and whose temperatures moved less than this since its last
# balance is not balanced again (a wire resting at the room), °C.
STEADY_C = 0.002
# How often the joints are balanced: one PWM period of the paper's 200 ms, as the headless
# joint plant balances once a period (at each heated wire's peak and at the end), s. Their
# encoders read the angle of the last balance.
BALANCE_S = 0.2


class SimDriver:
    name = "sim"

    def __init__(
        self,
        rig: RigParams,
        seed: int = 0,
        watchdog_ms: float = 50.0,
        clock: Callable[[], float] | None = None,
    ) -> None:
        self.params = rig
        self.n_channels = rig.n_wires
        self.watchdog_ms = watchdog_ms
        self._clock = clock if clock is not None else self.sim_time_s
        self._conv = conversion_ticks(rig)
        # The joints are balanced every BALANCE_S (a whole number of conversions), s.
        self._balance_ticks = self._conv * max(1, round(BALANCE_S / (rig.tick_s * self._conv)))
        self.joint_params = tuple(JointParams(rig.true_wire, rig.true_wire, j.mount) for j in rig.joints)
        self.moment_Nmm = [0.0] * len(rig.joints)  # an external moment on each joint (tests), N mm
        self.reset_rig(seed)
        self._last_kick: float | None = None
        self._watchdog_tripped = False
        self._open = False

    def reset_rig(self, seed: int) -> None:
        """A fresh rig at rest with this seed (runs on the sim are reproducible)."""
        self._rig = SimRig(self.params, seed)
        self._pending: list[np.ndarray] = []
        self.joints: list[JointState] = [joint_model.assembled(p) for p in self.joint_params]
        self._balanced_at: list[np.ndarray | None] = [None] * len(self.joint_params)
        self._joint_T: list[np.ndarray] = []
        self._joint_sw: list[np.ndarray] = []
        self._reading = self._make_reading(None)

    def sim_time_s(self) -> float:
        """The simulated rig's time, s: the ticks written so far."""
        return (self._rig.state.tick + len(self._pending)) * self.params.tick_s

    def open(self) -> None:
        self._open = True
        self._last_kick = self._clock()

    def close(self) -> None:
        self._flush()
        self._open = False

    def _make_reading(self, block_last: tuple[np.ndarray, np.ndarray, np.ndarray] | None) -> Reading:
        if block_last is None:
            state = self._rig.state
            meas, true = state.reading_C, state.T_C
            enc = encoder_counts(true, self.params)
        else:
            meas, true, enc = block_last
        return Reading(
            T_C=tuple(float(v) for v in meas),
            conversion=self._rig.state.tick // self._conv,
            encoder_counts=tuple(int(v) for v in enc),
            T_true_C=tuple(float(v) for v in true),
            joint_counts=self.joint_counts() if self.params.joints else None,
        )

    def joint_counts(self) -> tuple[int, ...]:
        """Each joint's encoder: its true angle in whole counts."""
        return tuple(
            round(s.angle_deg * j.counts_per_deg)
            for s, j in zip(self.joints, self.params.joints, strict=True)
        )

    def _flush(self) -> None:
        if not self._pending:
            return
        switch = np.array(self._pending, dtype=np.bool_)
        self._pending = []
        block = self._rig.step(switch)
        if self.params.joints:
            self._joint_T.append(block.T_true_C)
            self._joint_sw.append(switch)
            if self._rig.state.tick % self._balance_ticks == 0:
                self._balance()
        self._reading = self._make_reading((block.T_meas_C[-1], block.T_true_C[-1], block.encoder_counts[-1]))

    def _balance(self) -> None:
        """Each joint over the ticks since its last balance (one PWM period's worth)."""
        T, sw = np.concatenate(self._joint_T), np.concatenate(self._joint_sw)
        self._joint_T, self._joint_sw = [], []
        for k, (j, p) in enumerate(zip(self.params.joints, self.joint_params, strict=True)):
            cols = list(j.wires)
            pair = T[:, cols]
            heated = np.asarray(sw[:, cols].any(axis=0), dtype=np.bool_)
            last = self._balanced_at[k]
            if heated.any() or last is None or float(np.abs(pair[-1] - last).max()) > STEADY_C:
                self.joints[k] = balance_block(
                    self.joints[k], pair, p, self.moment_Nmm[k], (bool(heated[0]), bool(heated[1]))
                )
                self._balanced_at[k] = pair[-1].copy()

    def read(self) -> Reading:
        if self._watchdog_tripped:
            return replace(self._reading, faults=self._reading.faults | {Fault.WATCHDOG})
        return self._reading

    def write(self, outputs: Sequence[bool]) -> None:
        if len(outputs) != self.n_channels:
            raise ValueError(f"{len(outputs)} outputs for {self.n_channels} channels")
        state = [bool(o) and not self._watchdog_tripped for o in outputs]
        self._pending.append(np.array(state, dtype=np.bool_))
        if (self._rig.state.tick + len(self._pending)) % self._conv == 0:
            self._flush()

    def kick(self) -> None:
        now = self._clock()
        if self._last_kick is not None and (now - self._last_kick) * 1000.0 > self.watchdog_ms:
            self._watchdog_tripped = True
        self._last_kick = now

    def reset_watchdog(self) -> None:
        self._watchdog_tripped = False
        self._last_kick = self._clock()


def from_setup(setup: DriverSetup) -> SimDriver:
    """The entry point `sim` (smalab.hardware.registry): the simulated rig of the rig file."""
    if not isinstance(setup.config, RigParams):
        raise ValueError("the sim driver needs the simulated rig's parameters")
    return SimDriver(setup.config, seed=setup.seed, watchdog_ms=setup.watchdog_ms)
