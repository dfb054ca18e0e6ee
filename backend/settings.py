"""Every setting in one place, overridable by environment variables SMALAB_*.

Unsafe combinations are refused here: binding anything but loopback without
an auth token, limits outside what the hardware can take.
"""

from __future__ import annotations

import ipaddress
from pathlib import Path
from typing import Literal

from pydantic import Field, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="SMALAB_", extra="forbid")

    host: str = "127.0.0.1"
    port: int = Field(8000, ge=0, le=65535)
    viser_port: int = Field(8080, ge=0, le=65535)
    rig: Literal["sim"] = "sim"
    sim_speed: float = Field(1.0, ge=0.1, le=100.0, description="simulated seconds per wall second")
    sim_seed: int = 0
    sim_ambient_C: float = Field(22.0, ge=-10.0, le=45.0)
    sim_noise_C: float = Field(0.02, ge=0.0, le=5.0)
    n_wires: int = Field(1, ge=1, le=8)
    loop_rate_hz: float = Field(500.0, ge=100.0, le=2000.0)
    period_ms: float = Field(200.0, ge=20.0, le=1000.0)
    realtime: bool = True
    max_temperature_C: float = Field(90.0, ge=30.0, le=150.0)
    duty_limit: float = Field(0.9, gt=0.0, le=1.0)
    watchdog_ms: float = Field(50.0, ge=5.0, le=1000.0)
    storage_dir: Path = Path("data")
    auth_token: str | None = Field(None, min_length=16)
    lease_s: float = Field(30.0, ge=1.0, le=3600.0)
    max_upload_bytes: int = Field(32 * 1024 * 1024, ge=1024)
    allow_test_commands: bool = False
    panel_dir: Path | None = None  # the built panel; default: frontend/dist beside the package

    @model_validator(mode="after")
    def _safe(self) -> Settings:
        if not self.loopback and not self.auth_token:
            raise ValueError(f"binding {self.host} (not loopback) needs SMALAB_AUTH_TOKEN (16+ characters)")
        ticks = self.period_ms * self.loop_rate_hz / 1000.0
        if abs(ticks - round(ticks)) > 1e-9:
            raise ValueError(
                f"period {self.period_ms} ms is not a whole number of ticks at {self.loop_rate_hz} Hz"
            )
        return self

    @property
    def loopback(self) -> bool:
        if self.host == "localhost":
            return True
        try:
            return ipaddress.ip_address(self.host).is_loopback
        except ValueError:
            return False
