"""A reload mid-run (issue 14, the new-researcher review): the tab keeps its operator lease
(sessionStorage), so the operator is not locked out of their own run."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest
from playwright.sync_api import Page, expect

from tests.browser import panel_fixtures as fixtures
from tests.browser.conftest import ROOT
from tests.server import Server

page = fixtures.page  # the module's page


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    """A lease far longer than the test: a busy machine must not let it lapse mid-test."""
    assert (ROOT / "frontend" / "dist" / "index.html").exists(), "build the panel: ./scripts/setup"
    with Server(tmp_path_factory.mktemp("reload"), speed=5.0, SMALAB_LEASE_S="300") as srv:
        yield srv


LONG = {"kind": "steps", "name": "long hold", "steps": [{"T_C": 40, "hold_s": 600}]}


def start_long_run(page: Page, tmp_path: Path) -> None:
    f = tmp_path / "long.json"
    f.write_text(json.dumps(LONG))
    page.get_by_label("Trajectory file").set_input_files(str(f))
    expect(page.locator("#selected")).to_contain_text("long hold")
    page.get_by_role("button", name="Start", exact=True).click()
    expect(page.locator("#progress")).to_contain_text("running", timeout=30000)


def test_a_reload_mid_run_keeps_the_operators_control(page: Page, server: Server, tmp_path: Path) -> None:
    page.get_by_label("Your name").fill("Alice")
    page.get_by_role("button", name="Take control").click()
    expect(page.locator("#control")).to_have_text("control: Alice (you)", timeout=30000)
    start_long_run(page, tmp_path)
    rid = server.http.get("/api/health").json()["run_id"]
    assert rid is not None
    page.reload()
    expect(page.get_by_text("connected", exact=True)).to_be_visible(timeout=30000)
    expect(page.locator("#control")).to_have_text("control: Alice (you)", timeout=30000)
    expect(page.locator("#lease-reason")).to_be_hidden()
    expect(page.get_by_role("button", name="Release control")).to_be_enabled()
    expect(page.locator("#operate-run")).not_to_have_attribute("disabled", "")  # Start needs a selection too
    for name in ("Stop", "Reset"):
        expect(page.get_by_role("button", name=name, exact=True)).to_be_enabled()
    # the kept lease works: the run is stopped from the reloaded page, the lease still Alice's
    page.get_by_role("button", name="Stop", exact=True).click()
    assert server.wait_run(rid)["state"] == "stopped"
    expect(page.locator("#errors")).to_be_hidden()
    assert server.http.get("/api/health").json()["lease"]["holder"] == "Alice"
    page.get_by_role("button", name="Release control").click()
    expect(page.locator("#control")).to_have_text("control: free", timeout=30000)
