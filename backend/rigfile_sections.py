"""A rig file's sections, as pydantic models of the TOML (fields in docs/hardware.md; the
joints' sections in rigfile_joints.py). backend.rigfile reads the file into them and resolves
them into what the instrument runs."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from smalab.backend.control.feedforward import Eq13
from smalab.backend.rigfile_joints import JointSection, check_joints
from smalab.hardware import registry
from smalab.sim.params import (
    ThermalParams,
    WireParams,
)


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class LimitsSection(_Section):
    max_temperature_C: float = Field(90.0, ge=30.0, le=150.0)
    duty_limit: float = Field(0.9, gt=0.0, le=1.0)
    watchdog_ms: float = Field(50.0, ge=5.0, le=1000.0)


class WireSection(_Section):
    """The wire model (Table 1 by default)."""

    E_A_MPa: float = Field(104_310.0, gt=0)
    E_M_MPa: float = Field(48_690.0, gt=0)
    C_A_MPa_per_C: float = Field(30.0, gt=0)
    A_s_C: float = 39.5
    A_f_C: float = 64.5
    M_f_C: float = 28.0  # the cooling transformation (docs/joints.md): M_f < M_s
    M_s_C: float = 37.0
    C_M_MPa_per_C: float = Field(8.0, gt=0)
    sigma_s_cr_MPa: float = Field(100.0, gt=0)  # detwinning starts (Brinson 1993), MPa
    sigma_f_cr_MPa: float = Field(170.0, gt=0)  # and ends
    eps_L: float = Field(0.0195, gt=0, lt=0.1)
    d_cm: float = Field(0.05334, gt=0)
    r0_cm: float = Field(1.37, gt=0)
    length_cm: float = Field(2.1, gt=0)
    law: Literal["tanaka", "liang_rogers"] = "tanaka"

    @model_validator(mode="after")
    def _order(self) -> WireSection:
        if self.A_f_C <= self.A_s_C:
            raise ValueError(f"A_f_C ({self.A_f_C}) must be above A_s_C ({self.A_s_C})")
        if self.M_s_C <= self.M_f_C:
            raise ValueError(f"M_s_C ({self.M_s_C}) must be above M_f_C ({self.M_f_C})")
        if self.sigma_f_cr_MPa <= self.sigma_s_cr_MPa:
            raise ValueError(
                f"sigma_f_cr_MPa ({self.sigma_f_cr_MPa}) must be above sigma_s_cr_MPa ({self.sigma_s_cr_MPa})"
            )
        return self

    def params(self) -> WireParams:
        return WireParams(**self.model_dump())


class ThermalSection(_Section):
    """Eqs. 11-13: the thermal model and the feed-forward line."""

    a2_per_s: float = Field(0.047, gt=0, le=10)
    R_ohm: float = Field(0.35, gt=0)
    a1_c1: float = Field(7.99, ge=0)
    a1_k1_per_A2: float = Field(5.417, ge=0)
    a1_c2: float = Field(3.413, ge=0)
    a1_k2_per_A2: float = Field(0.112, ge=0)
    sensor_lag_s: float = Field(0.3, ge=0, le=10)
    eq13_slope_A2_per_C: float = Field(0.05515, gt=0)
    eq13_intercept_A2: float = -0.16978

    def params(self) -> ThermalParams:
        return ThermalParams(
            a2_per_s=self.a2_per_s,
            R_ohm=self.R_ohm,
            a1_c1=self.a1_c1,
            a1_k1_per_A2=self.a1_k1_per_A2,
            a1_c2=self.a1_c2,
            a1_k2_per_A2=self.a1_k2_per_A2,
        )

    def eq13(self) -> Eq13:
        return Eq13(self.eq13_slope_A2_per_C, self.eq13_intercept_A2)


class EncoderSection(_Section):
    L_cm: float = Field(1.0, gt=0)
    x_cm: float = 0.6
    y_cm: float = 0.0
    counts_per_rev: int = Field(4096, gt=0)


class LoadSection(_Section):
    kind: Literal["constant", "spring"] = "constant"
    sigma_MPa: float = 0.0
    stiffness_MPa: float = Field(0.0, ge=0)


class SimThermalSection(_Section):
    """How the simulated plant really is, where it differs from [thermal]."""

    a2_per_s: float | None = Field(None, gt=0, le=10)
    R_ohm: float | None = Field(None, gt=0)
    a1_c1: float | None = Field(None, ge=0)
    a1_k1_per_A2: float | None = Field(None, ge=0)
    a1_c2: float | None = Field(None, ge=0)
    a1_k2_per_A2: float | None = Field(None, ge=0)


class SimSection(_Section):
    seed: int = 0
    speed: float = Field(1.0, ge=0.1, le=100.0)
    noise_C: float = Field(0.02, ge=0.0, le=5.0)
    lag_s: float | None = Field(None, ge=0, le=10)
    ambient_C: float | None = Field(None, ge=-10.0, le=45.0)
    transformation_offset_C: float = Field(0.0, ge=-20, le=20)  # true wire's A_s/A_f vs the model's
    thermal: SimThermalSection = Field(default_factory=SimThermalSection)
    load: LoadSection = Field(default_factory=LoadSection)


class SerialSection(_Section):
    device: str = Field(min_length=1)
    baud: int = Field(460_800, gt=0)
    board_trip_C: float = Field(95.0, gt=0, le=120.0)
    comms_timeout_ms: float = Field(100.0, ge=20.0, le=5000.0)
    dry_run: bool = False


class S626Section(_Section):
    device: str = Field("/dev/comedi0", min_length=1)
    dio_subdevice: int = Field(2, ge=0)
    ai_subdevice: int = Field(0, ge=0)
    ai_range: int = Field(1, ge=0)  # the 626: 0 = ±5 V, 1 = ±10 V
    counter_subdevice: int = Field(5, ge=0)
    ssr_active_high: bool = True
    volts_offset_C: float = 0.0  # T = volts_offset_C + volts_slope_C_per_V * V
    volts_slope_C_per_V: float = Field(10.0, gt=0)


class WireChannel(_Section):
    name: str = Field("", max_length=60)
    channel: int = Field(ge=0, le=7)  # the board's channel (serial) or the SSR's DIO line (s626)
    ai_channel: int | None = Field(None, ge=0, le=15)  # s626: the RTD conditioner's analog input
    counter_channel: int | None = Field(None, ge=0, le=5)  # s626: the encoder's counter


BUILT_IN_SECTIONS = ("sim", "serial", "s626")  # the built-in drivers' own sections


class RigFile(_Section):
    name: str = Field("rig", min_length=1, max_length=80)
    # An entry-point name in the group smalab.drivers (docs/drivers.md): sim, serial, s626 or a lab's own.
    driver: str = Field("sim", min_length=1, max_length=80)
    supply_current_A: float = Field(2.0, gt=0, le=20)
    period_ms: float = Field(200.0, ge=20.0, le=1000.0)
    loop_rate_hz: float = Field(500.0, ge=100.0, le=2000.0)
    ambient_C: float = Field(22.0, ge=-10.0, le=45.0)  # the room the feed-forward assumes, °C
    has_encoder: bool = True
    limits: LimitsSection = Field(default_factory=LimitsSection)
    wire: WireSection = Field(default_factory=WireSection)
    thermal: ThermalSection = Field(default_factory=ThermalSection)
    encoder: EncoderSection = Field(default_factory=EncoderSection)
    wires: list[WireChannel] = Field(
        default_factory=lambda: [WireChannel(channel=0)], min_length=1, max_length=8
    )
    joint: list[JointSection] = Field(default_factory=list)  # the cannula: rigfile_joints.py
    sim: SimSection | None = None
    serial: SerialSection | None = None
    s626: S626Section | None = None
    driver_options: dict[str, Any] | None = None  # for a lab's own driver: passed to it as they are

    @field_validator("driver")
    @classmethod
    def _installed(cls, name: str) -> str:
        if name not in registry.installed():
            raise registry.unknown(name)
        return name

    @model_validator(mode="after")
    def _consistent(self) -> RigFile:
        channels = [w.channel for w in self.wires]
        if len(set(channels)) != len(channels):
            raise ValueError(f"wires: two wires on one channel ({channels})")
        if self.driver == "serial" and self.serial is None:
            raise ValueError('driver "serial" needs a [serial] section with the device')
        if self.driver == "s626" and any(w.ai_channel is None for w in self.wires):
            raise ValueError('driver "s626": every [[wires]] entry needs ai_channel (the RTD input)')
        for section in BUILT_IN_SECTIONS:
            if getattr(self, section) is not None and section != self.driver:
                raise ValueError(
                    f'a [{section}] section is for driver "{section}"; this rig is "{self.driver}"'
                )
        if self.driver_options is not None and self.driver in BUILT_IN_SECTIONS:
            raise ValueError(
                f'[driver_options] is for a lab\'s own driver; driver "{self.driver}" takes [{self.driver}]'
            )
        check_joints(self)
        return self
