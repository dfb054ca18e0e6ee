"""Parameters of the wire, the thermal plant, the sensors and the rig.

Defaults are the paper's (Ayvali & Desai 2013, Table 1 and section 3.1).
Units sit in the field names: _MPa, _C (degrees Celsius), _cm, _s, _A, _ohm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Literal

Law = Literal["tanaka", "liang_rogers"]


@dataclass(frozen=True)
class WireParams:
    """Constitutive and geometric parameters of one arc-annealed nitinol wire (Table 1)."""

    E_A_MPa: float = 104_310.0  # austenite modulus, 104.31 GPa
    E_M_MPa: float = 48_690.0  # martensite modulus, 48.69 GPa
    C_A_MPa_per_C: float = 30.0  # stress influence coefficient, 30 MPa/°C
    A_s_C: float = 39.5  # austenite start, °C
    A_f_C: float = 64.5  # austenite finish, °C
    # Not in Table 1 (choices, docs/joints.md "The wire"): the cooling transformation
    # runs from M_s down to M_f (the wire counts as back in martensite below M_f);
    # M_f sits 6 °C above the 22 °C room so that passive cooling reaches it.
    M_f_C: float = 28.0
    M_s_C: float = 37.0
    # Brinson 1993 (Table 1 there): martensite's stress influence coefficient and the
    # critical stresses between which twinned martensite detwins (outer-fibre, MPa).
    C_M_MPa_per_C: float = 8.0
    sigma_s_cr_MPa: float = 100.0
    sigma_f_cr_MPa: float = 170.0
    eps_L: float = 0.0195  # maximum recoverable strain (straight wire), 1
    sigma0_MPa: float = 0.0  # stress of the reference state (straight, martensite)
    d_cm: float = 0.05334  # wire diameter, cm
    r0_cm: float = 1.37  # annealed arc radius, cm
    length_cm: float = 2.1  # wire length, cm
    law: Law = "tanaka"  # martensite fraction on heating: Eq. 7 or Eq. 6

    def __post_init__(self) -> None:
        for name in ("E_A_MPa", "E_M_MPa", "C_A_MPa_per_C", "eps_L", "d_cm", "r0_cm", "length_cm"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"wire {name} must be finite and > 0, got {value}")
        if not self.A_f_C > self.A_s_C:
            raise ValueError(f"wire A_f_C ({self.A_f_C}) must exceed A_s_C ({self.A_s_C})")
        if not self.M_s_C > self.M_f_C:
            raise ValueError(f"wire M_s_C ({self.M_s_C}) must exceed M_f_C ({self.M_f_C})")
        if not (self.C_M_MPa_per_C > 0 and self.sigma_f_cr_MPa > self.sigma_s_cr_MPa > 0):
            raise ValueError("wire C_M_MPa_per_C must be > 0 and 0 < sigma_s_cr_MPa < sigma_f_cr_MPa")
        if self.law not in ("tanaka", "liang_rogers"):
            raise ValueError(f"wire law must be 'tanaka' or 'liang_rogers', got {self.law!r}")

    def shifted(self, offset_C: float) -> WireParams:
        """The same wire with its transformation temperatures moved by offset_C (°C)."""
        return replace(
            self,
            A_s_C=self.A_s_C + offset_C,
            A_f_C=self.A_f_C + offset_C,
            M_f_C=self.M_f_C + offset_C,
            M_s_C=self.M_s_C + offset_C,
        )


@dataclass(frozen=True)
class ThermalParams:
    """The empirical thermal model of Eqs. 8, 11 and 12 (section 3.1)."""

    a2_per_s: float = 0.047  # inverse time constant, 1/s
    R_ohm: float = 0.35  # wire resistance, Ω
    # Eq. 12: a1(x) = c1 exp(-k1 x) + c2 exp(-k2 x), x = duty * I^2 in A^2
    a1_c1: float = 7.99
    a1_k1_per_A2: float = 5.417
    a1_c2: float = 3.413
    a1_k2_per_A2: float = 0.112
    # Window over which the power I^2 s(t) is averaged to evaluate a1 (s).
    # SPEC suggests about 0.1 s; that breaks the paper's finding that only the
    # duty matters for P up to 500 ms (see docs/physics.md), so we use 1 s.
    power_window_s: float = 1.0

    def __post_init__(self) -> None:
        if not (self.a2_per_s > 0 and self.R_ohm > 0 and self.power_window_s > 0):
            raise ValueError("thermal a2_per_s, R_ohm and power_window_s must be > 0")


@dataclass(frozen=True)
class RTDParams:
    """The RTD glued to the wire: first-order lag, white noise, quantisation."""

    lag_s: float = 0.3  # first-order time constant, s
    noise_C: float = 0.02  # white noise standard deviation, °C
    quant_C: float = 0.01  # reading resolution, °C (0 = none)
    conversion_hz: float = 50.0  # new readings per second (the reading holds between)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.noise_C) and self.noise_C >= 0):
            raise ValueError(f"RTD noise_C must be finite and >= 0, got {self.noise_C}")
        if not (self.lag_s >= 0 and self.quant_C >= 0 and self.conversion_hz > 0):
            raise ValueError("RTD lag_s and quant_C must be >= 0, conversion_hz > 0")


@dataclass(frozen=True)
class EncoderParams:
    """The rotary encoder of Fig. 4/5: a pin at distance L from the encoder axis.

    The clamp is at the origin with the straight wire along +x; the encoder
    axis sits at (x_cm, y_cm). At theta = 0 the wire is straight (Eq. 2).
    """

    L_cm: float = 1.0
    x_cm: float = 0.6
    y_cm: float = 0.0
    counts_per_rev: int = 4096  # after quadrature decoding

    def __post_init__(self) -> None:
        if not (self.L_cm > 0 and self.counts_per_rev > 0):
            raise ValueError("encoder L_cm and counts_per_rev must be > 0")


@dataclass(frozen=True)
class LoadParams:
    """The load on the wire's tip, as outer-fibre stress.

    constant: sigma = sigma_MPa (a hanging mass). spring: sigma = sigma_MPa +
    stiffness_MPa * (eps_L - eps), rising as the wire recovers its arc.
    """

    kind: Literal["constant", "spring"] = "constant"
    sigma_MPa: float = 0.0
    stiffness_MPa: float = 0.0  # MPa per unit strain recovered

    def __post_init__(self) -> None:
        if self.kind not in ("constant", "spring"):
            raise ValueError(f"load kind must be 'constant' or 'spring', got {self.kind!r}")
        if not (math.isfinite(self.sigma_MPa) and math.isfinite(self.stiffness_MPa)):
            raise ValueError("load sigma_MPa and stiffness_MPa must be finite")
        if self.stiffness_MPa < 0:
            raise ValueError("load stiffness_MPa must be >= 0")


@dataclass(frozen=True)
class SimJoint:
    """A simulated antagonistic joint (a rig file's `[[joint]]`): its two wires and its encoder.

    The wires are rig wire indices (a bends toward + angles); both are the rig's
    true wire (sim/joint_model.py balances them); the encoder on the joint's
    axis reads the true angle in whole counts of 1/counts_per_deg degree."""

    wires: tuple[int, int]
    mount: float = 0.5  # each wire's neutral strain share (sim/joint_model.py)
    counts_per_deg: float = 4096.0 / 360.0

    def __post_init__(self) -> None:
        if self.wires[0] == self.wires[1] or min(self.wires) < 0:
            raise ValueError(f"a joint's two wires must be distinct indices >= 0, got {self.wires}")
        if not (0.0 < self.mount < 1.0 and self.counts_per_deg > 0.0):
            raise ValueError("mount must be in (0, 1) and counts_per_deg > 0")


@dataclass(frozen=True)
class RigParams:
    """Everything the simulated rig needs: wires on one supply, sensors, room."""

    n_wires: int = 1
    tick_s: float = 0.002  # loop tick, s (500 Hz)
    ambient_C: float = 22.0
    current_A: float = 2.0  # supply current while a switch is closed, A
    thermal: ThermalParams = field(default_factory=ThermalParams)
    rtd: RTDParams = field(default_factory=RTDParams)
    encoder: EncoderParams = field(default_factory=EncoderParams)
    # The wire as it really is; the controller's model is given separately.
    true_wire: WireParams = field(default_factory=WireParams)
    load: LoadParams = field(default_factory=LoadParams)
    # Antagonistic joints (none: every wire on its own, as before).
    joints: tuple[SimJoint, ...] = ()

    def __post_init__(self) -> None:
        if self.n_wires < 1:
            raise ValueError(f"n_wires must be >= 1, got {self.n_wires}")
        paired = [w for j in self.joints for w in j.wires]
        if len(set(paired)) != len(paired) or any(w >= self.n_wires for w in paired):
            raise ValueError(f"joint wires {paired}: each a distinct wire of the {self.n_wires}")
        if not (self.tick_s > 0 and self.current_A > 0 and math.isfinite(self.ambient_C)):
            raise ValueError("tick_s and current_A must be > 0 and ambient_C finite")
