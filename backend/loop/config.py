"""The loop's configuration (`LoopConfig`) and the rig's driver built from it (`make_driver`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from smalab.backend.loop.safety import SafetyLimits
from smalab.hardware import registry
from smalab.hardware.driver import Driver
from smalab.hardware.registry import DriverSetup
from smalab.hardware.s626_driver import S626Config
from smalab.hardware.serial_driver import SerialConfig
from smalab.sim.params import RigParams


@dataclass(frozen=True)
class LoopConfig:
    rig: RigParams = field(default_factory=RigParams)
    driver: str = "sim"
    serial: SerialConfig | None = None  # driver "serial"
    s626: S626Config | None = None  # driver "s626"
    channels: tuple[int, ...] = ()  # each wire's channel (empty: 0, 1, ...)
    driver_options: dict[str, Any] = field(default_factory=dict)  # a lab's own driver's [driver_options]
    sim_speed: float = 1.0
    period_ms: float = 200.0
    limits: SafetyLimits = field(default_factory=SafetyLimits)
    seed: int = 0
    watchdog_ms: float = 50.0
    realtime: bool = True
    allow_test_commands: bool = False
    stats_every_s: float = 0.5  # wall seconds between stats events
    parent_pid: int | None = None
    start_tripped: str | None = None  # a restarted loop comes up latched off

    @property
    def tick_s(self) -> float:
        return self.rig.tick_s

    @property
    def rate_hz(self) -> float:
        return 1.0 / self.rig.tick_s


def make_driver(cfg: LoopConfig) -> Driver:
    """The rig's driver by its entry-point name (smalab.hardware.registry), built, not opened."""
    builtin_config = {"sim": cfg.rig, "serial": cfg.serial, "s626": cfg.s626}.get(cfg.driver)
    setup = DriverSetup(
        name=cfg.driver,
        channels=cfg.channels or tuple(range(cfg.rig.n_wires)),
        tick_s=cfg.tick_s,
        watchdog_ms=cfg.watchdog_ms,
        supply_current_A=cfg.rig.current_A,
        seed=cfg.seed,
        options=cfg.driver_options,
        config=builtin_config,
    )
    return registry.make(setup)
