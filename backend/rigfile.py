"""Rig files: one TOML file describes a rig (examples in rigs/, fields in docs/hardware.md).

The driver and its device, the wires and their channels, the wire model and
the thermal calibration the controller uses, the supply current and the
limits. For the simulated rig, `[sim]` may also say how the simulated wire
really is (a different room, a different heat loss), so a calibration can be
tried against a plant that differs from the model.

A wrong file is refused with the line and the field: "rigs/x.toml line 12,
thermal.a2_per_s: Input should be greater than 0".
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from smalab.backend.control.controllers import PlantKnowledge
from smalab.backend.rigfile_sections import BUILT_IN_SECTIONS, RigFile
from smalab.backend.tomlfile import parse_toml, read_text
from smalab.hardware import registry
from smalab.hardware.s626_config import S626Config, S626Wire
from smalab.hardware.serial_config import SerialConfig
from smalab.sim.params import (
    EncoderParams,
    LoadParams,
    RigParams,
    RTDParams,
    SimJoint,
    WireParams,
)


class RigFileError(ValueError):
    """A rig file that cannot be used; the message names the file, line and field."""


@dataclass(frozen=True)
class RigSpec:
    """A rig resolved for the instrument: what the loop and the controllers get."""

    name: str
    driver: str  # its entry-point name (smalab.hardware.registry)
    source: str  # the file, or "built-in"
    file: RigFile
    rig: RigParams  # the simulated rig's truth; for hardware, its shape (wires, tick, current)
    model_wire: WireParams
    plant: PlantKnowledge  # what the controllers know: room, supply, lag, Eqs. 11-13
    serial: SerialConfig | None = None
    s626: S626Config | None = None

    @property
    def device(self) -> str | None:
        if self.file.serial is not None:
            return self.file.serial.device
        if self.file.s626 is not None:
            return self.file.s626.device
        device = self.options.get("device")
        return device if isinstance(device, str) else None

    @property
    def options(self) -> dict[str, Any]:
        """A lab's own driver's [driver_options] (empty for the built-in drivers)."""
        return dict(self.file.driver_options or {})

    @property
    def channels(self) -> tuple[int, ...]:
        return tuple(w.channel for w in self.file.wires)

    def driver_setup(self) -> registry.DriverSetup:
        """What this rig's driver is built from (the loop process builds the same from its
        LoopConfig: backend.loop.config.make_driver)."""
        config = {"sim": self.rig, "serial": self.serial, "s626": self.s626}.get(self.driver)
        return registry.DriverSetup(
            name=self.driver,
            channels=self.channels,
            tick_s=self.rig.tick_s,
            watchdog_ms=self.file.limits.watchdog_ms,
            supply_current_A=self.file.supply_current_A,
            seed=self.seed,
            options=self.options,
            config=config,
        )

    @property
    def sim_speed(self) -> float:
        return self.file.sim.speed if self.file.sim is not None else 1.0

    @property
    def seed(self) -> int:
        return self.file.sim.seed if self.file.sim is not None else 0


def resolve(f: RigFile, source: str = "built-in") -> RigSpec:
    model_wire = f.wire.params()
    thermal = f.thermal.params()
    sim = f.sim
    true_thermal = thermal
    rtd = RTDParams(lag_s=f.thermal.sensor_lag_s)
    ambient = f.ambient_C
    true_wire = model_wire
    load = LoadParams()
    if sim is not None:
        overrides = {k: v for k, v in sim.thermal.model_dump().items() if v is not None}
        true_thermal = replace(thermal, **overrides)
        rtd = RTDParams(
            lag_s=sim.lag_s if sim.lag_s is not None else f.thermal.sensor_lag_s, noise_C=sim.noise_C
        )
        ambient = sim.ambient_C if sim.ambient_C is not None else f.ambient_C
        true_wire = model_wire.shifted(sim.transformation_offset_C)
        load = LoadParams(**sim.load.model_dump())
    rig = RigParams(
        n_wires=len(f.wires),
        tick_s=1.0 / f.loop_rate_hz,
        ambient_C=ambient,
        current_A=f.supply_current_A,
        thermal=true_thermal,
        rtd=rtd,
        encoder=EncoderParams(**f.encoder.model_dump()),
        true_wire=true_wire,
        load=load,
        joints=tuple(
            SimJoint(j.wires, j.mount, j.counts_per_deg if j.counts_per_deg is not None else 4096.0 / 360.0)
            for j in f.joint
        ),
    )
    plant = PlantKnowledge(
        ambient_C=f.ambient_C,
        current_A=f.supply_current_A,
        period_ms=f.period_ms,
        sensor_lag_s=f.thermal.sensor_lag_s,
        thermal=thermal,
        eq13=f.thermal.eq13(),
    )
    serial = None
    if f.serial is not None:
        serial = SerialConfig(
            device=f.serial.device,
            channels=tuple(w.channel for w in f.wires),
            joint_channels=tuple(j.encoder_channel for j in f.joint),
            wire_encoders=f.has_encoder,
            baud=f.serial.baud,
            watchdog_ms=round(f.limits.watchdog_ms),
            trip_C=f.serial.board_trip_C,
            armed=not f.serial.dry_run,
            comms_timeout_ms=f.serial.comms_timeout_ms,
        )
    s626 = None
    if f.s626 is not None:
        c = f.s626
        s626 = S626Config(
            wires=tuple(
                S626Wire(
                    offset_C=c.volts_offset_C,
                    slope_C_per_V=c.volts_slope_C_per_V,
                    ssr_channel=w.channel,
                    ssr_subdevice=c.dio_subdevice,
                    rtd_channel=w.ai_channel if w.ai_channel is not None else 0,
                    rtd_subdevice=c.ai_subdevice,
                    rtd_range=c.ai_range,
                    encoder_channel=w.counter_channel if f.has_encoder else None,
                    encoder_subdevice=(
                        c.counter_subdevice if f.has_encoder and w.counter_channel is not None else None
                    ),
                )
                for w in f.wires
            ),
            device=c.device,
            active_high=c.ssr_active_high,
            joint_encoders=tuple(
                (c.counter_subdevice, j.encoder_channel) if j.encoder_channel is not None else None
                for j in f.joint
            ),
        )
    spec = RigSpec(f.name, f.driver, source, f, rig, model_wire, plant, serial, s626)
    if f.driver not in BUILT_IN_SECTIONS:
        # A lab's own driver is built once here (not opened) so that its options are
        # refused in words when the file is read, not later in the loop process.
        try:
            registry.make(spec.driver_setup())
        except ValueError:
            raise
        except Exception as exc:
            raise ValueError(f'driver "{f.driver}": {type(exc).__name__}: {exc}') from exc
    return spec


def parse_rig_file(text: str, source: str = "<rig file>") -> RigFile:
    return parse_toml(text, source, RigFile, RigFileError)


def load_rig_file(path: Path) -> RigSpec:
    text = read_text(path, "rig file", RigFileError)
    f = parse_rig_file(text, str(path))
    try:
        return resolve(f, str(path))
    except ValueError as exc:  # what the driver's own configuration refuses
        raise RigFileError(f"{path}: {exc}") from None


def builtin_rig(
    kind: str,
    *,
    device: str | None = None,
    n_wires: int = 1,
    loop_rate_hz: float = 500.0,
    period_ms: float = 200.0,
    ambient_C: float = 22.0,
    noise_C: float = 0.02,
    seed: int = 0,
    sim_speed: float = 1.0,
    max_temperature_C: float = 90.0,
    duty_limit: float = 0.9,
    watchdog_ms: float = 50.0,
) -> RigSpec:
    """The rig `--rig sim` or `--rig serial --device D` means, from the settings."""
    base: dict[str, Any] = {
        "name": f"{kind} rig",
        "driver": kind,
        "period_ms": period_ms,
        "loop_rate_hz": loop_rate_hz,
        "ambient_C": ambient_C,
        "limits": {
            "max_temperature_C": max_temperature_C,
            "duty_limit": duty_limit,
            "watchdog_ms": watchdog_ms,
        },
        "wires": [{"name": f"wire {i}", "channel": i} for i in range(n_wires)],
    }
    if kind == "sim":
        base["name"] = "simulated rig"
        base["sim"] = {"seed": seed, "speed": sim_speed, "noise_C": noise_C}
    elif kind == "serial":
        if not device:
            raise RigFileError(
                "--rig serial needs --device (for example /dev/ttyACM0, or the emulator's /dev/pts/N)"
            )
        base["name"] = f"serial board on {device}"
        base["serial"] = {"device": device}
    else:
        raise RigFileError(f"--rig {kind}: give a rig file for this driver (see rigs/)")
    try:
        return resolve(RigFile.model_validate(base))
    except ValidationError as exc:
        raise RigFileError(
            "; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in exc.errors())
        ) from None
