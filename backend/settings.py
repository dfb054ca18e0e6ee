"""Every setting in one place, overridable by environment variables SMALAB_*.

Unsafe combinations are refused here: binding anything but loopback without
an auth token, limits outside what the hardware can take.
"""

from __future__ import annotations

import ipaddress
from pathlib import Path
from typing import Any

from pydantic import Field, ValidationError, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from smalab.backend.rigfile import RigFileError, RigSpec, builtin_rig, load_rig_file, resolve


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="SMALAB_", extra="forbid")

    host: str = "127.0.0.1"
    port: int = Field(8000, ge=0, le=65535)
    viser_port: int = Field(8080, ge=0, le=65535)
    rig: str = Field("sim", min_length=1, description='"sim", "serial" (with device) or a rig file (.toml)')
    device: str | None = Field(None, min_length=1, description="the serial board's port for rig = serial")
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
    # Below this much free space (MB) no run starts, and a recording run ends tripped.
    storage_min_free_mb: float = Field(64.0, ge=0.0)
    # every run's metadata to start from (`smalab serve --meta KEY=VALUE --tag T`); a run's own over it
    run_metadata: dict[str, Any] = Field(default_factory=dict)
    auth_token: str | None = Field(None, min_length=16)
    lease_s: float = Field(30.0, ge=1.0, le=3600.0)
    max_upload_bytes: int = Field(32 * 1024 * 1024, ge=1024)
    # Host names (besides loopback, localhost and the bound address) the server is served as,
    # comma-separated; "*" allows any (docs/security.md: DNS rebinding).
    allowed_hosts: str = ""
    max_upload_rows: int = Field(200_000, ge=10, description="data rows of an uploaded CSV")
    max_trajectory_bytes: int = Field(4 * 1024 * 1024, ge=1024, description="a stored trajectory's JSON")
    max_trajectory_s: float = Field(86_400.0, gt=0, description="a trajectory's total duration, s")
    preview_per_s: float = Field(5.0, gt=0, description="POST /api/trajectories/preview: requests per second")
    preview_burst: int = Field(20, ge=1, description="... and the burst allowed above that rate")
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

    def rig_spec(self) -> tuple[RigSpec, Settings]:
        """The rig these settings name, and the settings with the rig file's
        period, rate, limits and simulation values in place of the defaults."""
        if self.rig in ("sim", "serial"):
            spec = builtin_rig(
                self.rig,
                device=self.device,
                n_wires=self.n_wires,
                loop_rate_hz=self.loop_rate_hz,
                period_ms=self.period_ms,
                ambient_C=self.sim_ambient_C,
                noise_C=self.sim_noise_C,
                seed=self.sim_seed,
                sim_speed=self.sim_speed,
                max_temperature_C=self.max_temperature_C,
                duty_limit=self.duty_limit,
                watchdog_ms=self.watchdog_ms,
            )
            if spec.driver != "sim" and self.sim_speed != 1.0:
                raise RigFileError("a real rig runs in real time: --sim-speed is for the simulated rig only")
            return spec, self
        path = Path(self.rig)
        if path.suffix.lower() != ".toml" and not path.exists():
            raise RigFileError(f'--rig {self.rig}: not "sim", "serial" or a rig file (.toml)')
        spec = load_rig_file(path)
        f = spec.file
        explicit = self.model_fields_set
        for name, value in (("n_wires", len(f.wires)), ("loop_rate_hz", f.loop_rate_hz)):
            if name in explicit and getattr(self, name) != value:
                raise RigFileError(
                    f"{name} {getattr(self, name):g} disagrees with the rig file {path} ({value:g}): "
                    "the rig file says what the rig is; change it there"
                )
        # A limit or the period given on the command line (or SMALAB_*) that the file leaves
        # at its default is taken; one that the file sets too must agree with it.
        limits = {"max_temperature_C", "duty_limit", "watchdog_ms"}
        overrides: dict[str, Any] = {}
        for name in (*sorted(limits), "period_ms"):
            in_file = name in (f.limits.model_fields_set if name in limits else f.model_fields_set)
            ours = getattr(self, name)
            theirs = getattr(f.limits, name) if name in limits else getattr(f, name)
            if name in explicit and ours != theirs:
                if in_file:
                    raise RigFileError(
                        f"{name} {ours:g} disagrees with the rig file {path} ({theirs:g}); change one of them"
                    )
                overrides[name] = ours
        if overrides:
            lim = {k: v for k, v in overrides.items() if k in limits}
            top = {k: v for k, v in overrides.items() if k not in limits}
            f = f.model_copy(update={**top, "limits": f.limits.model_copy(update=lim)})
            spec = resolve(f, spec.source)
        update = {
            "n_wires": len(f.wires),
            "loop_rate_hz": f.loop_rate_hz,
            "period_ms": f.period_ms,
            "max_temperature_C": f.limits.max_temperature_C,
            "duty_limit": f.limits.duty_limit,
            "watchdog_ms": f.limits.watchdog_ms,
            "device": spec.device,
        }
        if f.sim is not None:
            # the command line's --sim-speed still wins over the file's speed
            speed = self.sim_speed if "sim_speed" in self.model_fields_set else f.sim.speed
            update |= {"sim_speed": speed, "sim_seed": f.sim.seed, "sim_noise_C": f.sim.noise_C}
        elif self.sim_speed != 1.0:
            raise RigFileError("a real rig runs in real time: --sim-speed is for the simulated rig only")
        try:  # validated again as a whole: the period must still be whole ticks
            resolved = Settings.model_validate({**self.model_dump(), **update})
        except ValidationError as exc:
            raise RigFileError(f"{path}: " + "; ".join(e["msg"] for e in exc.errors())) from None
        return spec, resolved

    @property
    def allowed_host_names(self) -> list[str]:
        return [h.strip() for h in self.allowed_hosts.split(",") if h.strip()]

    @property
    def loopback(self) -> bool:
        if self.host == "localhost":
            return True
        try:
            return ipaddress.ip_address(self.host).is_loopback
        except ValueError:
            return False
