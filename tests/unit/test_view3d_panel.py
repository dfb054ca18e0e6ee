"""The 3D view opens with viser's developer sidebar (its control panel) minimized: the scene is
what the operator came for (issue 14 §3)."""

from __future__ import annotations

import warnings

from viser import _messages

from smalab.backend.view3d import WireView
from smalab.sim.params import RigParams, WireParams


def test_the_developer_sidebar_starts_minimized() -> None:
    view = WireView(RigParams(), WireParams(), port=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)  # no deprecated viser API
        view.start()
    try:
        sent = list(view.server._websock_server._broadcast_buffer.message_from_id.values())
        collapsed = [m for m in sent if isinstance(m, _messages.GuiSetPanelCollapsedMessage)]
        assert collapsed and collapsed[-1].collapsed is True  # replayed to every client that connects
    finally:
        view.stop()
