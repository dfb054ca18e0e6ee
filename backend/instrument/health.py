"""What the backend knows of the loop (from its events), and the health built from it
(GET /api/health, and the status a WebSocket client is sent on connecting)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from smalab.backend import __version__
from smalab.backend.loop.timing import sim_clock_health
from smalab.backend.rigfile import RigSpec
from smalab.backend.settings import Settings


@dataclass
class LoopView:
    """What the backend knows of the loop, from its events."""

    ready: bool = False
    tripped: str | None = None
    stats: dict[str, Any] = field(default_factory=dict)  # the latest Stats event's figures
    realtime: dict[str, bool] = field(default_factory=dict)
    restarts: int = 0
    last_row: dict[str, Any] = field(default_factory=dict)
    driver_error: str | None = None  # why the driver would not open, if it would not


def health_report(
    view: LoopView, settings: Settings, spec: RigSpec, *, alive: bool, pid: int | None, run_id: int | None
) -> dict[str, Any]:
    """The instrument's health, as the API's HealthPublic has it (the caller holds the instrument's lock)."""
    stats = view.stats
    return {
        "status": "ok" if view.ready and alive else "degraded",
        "version": __version__,
        "driver": spec.driver,
        "rig": spec.name,
        "driver_error": view.driver_error,
        "n_wires": spec.rig.n_wires,
        "sim_speed": settings.sim_speed,
        "safety": {
            "tripped": view.tripped is not None,
            "reason": view.tripped,
            "max_temperature_C": settings.max_temperature_C,
            "duty_limit": settings.duty_limit,
        },
        "run_id": run_id,
        "loop": {
            "rate_hz": settings.loop_rate_hz,
            "ticks": int(stats.get("ticks", 0)),
            "late_ticks": int(stats.get("late_ticks", 0)),
            "lateness_us": {k: float(stats.get(k, 0.0)) for k in ("p50", "p99", "p999", "max")},
            "realtime": view.realtime,
            "restarts": view.restarts,
            "pid": pid,
            "events_dropped": int(stats.get("events_dropped", 0)),
            "gc_max_us": float(stats.get("gc_max_us", 0.0)),
            "sim_clock": sim_clock_health(settings.sim_speed, stats) if spec.driver == "sim" else None,
        },
        "latest": view.last_row,
    }
