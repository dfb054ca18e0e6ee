"""The 3D view's own server (viser, in this process): on loopback only, its share-URL handlers
gone, and its port answering only requests that carry the proxy's secret header."""

from __future__ import annotations

from collections.abc import Iterator

import httpx
import pytest
from viser import _messages

from smalab.backend.view3d import WireView
from smalab.backend.view3d_guard import PROXY_HEADER, PROXY_PATH
from smalab.sim.params import RigParams, WireParams


@pytest.fixture
def view() -> Iterator[WireView]:
    v = WireView(RigParams(), WireParams(), port=0)
    v.start()
    try:
        yield v
    finally:
        v.stop()


@pytest.mark.filterwarnings("ignore:`control_layout` is deprecated:DeprecationWarning")
def test_viser_is_on_loopback_without_share_url_and_answers_only_the_proxy(view: WireView) -> None:
    assert view.server.get_host() == "127.0.0.1"
    assert view.url == PROXY_PATH
    handlers = view.server._websock_server._incoming_handlers
    assert _messages.ShareUrlRequest not in handlers and _messages.ShareUrlDisconnect not in handlers
    assert view.server.request_share_url() is None  # nothing contacts share.viser.studio
    base = f"http://127.0.0.1:{view.port}/"
    assert httpx.get(base, timeout=30).status_code == 403
    assert httpx.get(base, headers={PROXY_HEADER: "guess"}, timeout=30).status_code == 403
    page = httpx.get(base, headers={PROXY_HEADER: view.proxy_secret}, timeout=30)
    assert page.status_code == 200 and "<title>Viser</title>" in page.text
