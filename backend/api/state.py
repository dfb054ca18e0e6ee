"""What the API's lifespan holds: one typed record on `app.state.lab`.

Routes reach it through the `lab` dependency (`deps.py`), never a module
global nor an untyped dict, so a route that runs before start-up (or after
shut-down) answers 503 instead of an AttributeError.
"""

from __future__ import annotations

from dataclasses import dataclass

from smalab.backend.api.access import Access
from smalab.backend.api.ratelimit import TokenBucket
from smalab.backend.api.telemetry import TelemetryHub
from smalab.backend.api.viewproxy import ViewProxy
from smalab.backend.instrument import Instrument
from smalab.backend.settings import Settings
from smalab.backend.view3d import WireView


@dataclass(frozen=True)
class Lab:
    """The running instrument and the API's own parts around it."""

    settings: Settings
    instrument: Instrument
    hub: TelemetryHub
    access: Access
    view: WireView
    preview_limit: TokenBucket
    view_proxy: ViewProxy  # the 3D view at /view/ (viser on loopback)
