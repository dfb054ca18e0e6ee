"""A module's server and page for the panel tests of issue 14 (the 3D view off: headless
chromium draws its WebGL in software, which starves a 2-core machine)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from playwright.sync_api import Browser, Page

from tests.browser.conftest import ROOT, panel_page
from tests.server import Server


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    assert (ROOT / "frontend" / "dist" / "index.html").exists(), "build the panel: ./scripts/setup"
    with Server(tmp_path_factory.mktemp("panel"), speed=5.0) as srv:
        yield srv


@pytest.fixture
def page(browser: Browser, server: Server, request: pytest.FixtureRequest) -> Iterator[Page]:
    with panel_page(browser, server.url, request.node.name, show_3d=False) as pg:
        yield pg
    for run in server.http.get("/api/queue").json()["data"]:  # leave the rig idle for the next test
        server.http.delete(f"/api/queue/{run['id']}")
    server.http.post("/api/estop")
    server.http.post("/api/reset")
