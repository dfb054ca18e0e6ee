"""The operator lease lapses as the watchers' banner promises (issue 14, the new-researcher
review): nothing in the holder's idle panel renews it (only their own changes do), so another
user can take control lease_s after the holder's last change; the holder's panel says in words
that its control lapsed."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from playwright.sync_api import Browser, Page, expect

from tests.browser.conftest import ROOT, panel_page
from tests.server import Server

LEASE_S = 15  # s: longer than any renewal period a panel might use, short for a test


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    assert (ROOT / "frontend" / "dist" / "index.html").exists(), "build the panel: ./scripts/setup"
    with Server(tmp_path_factory.mktemp("lease"), speed=5.0, SMALAB_LEASE_S=str(LEASE_S)) as srv:
        yield srv


@pytest.fixture
def page(browser: Browser, server: Server, request: pytest.FixtureRequest) -> Iterator[Page]:
    with panel_page(browser, server.url, request.node.name, show_3d=False) as pg:
        yield pg


def test_an_idle_holders_lease_lapses_and_another_user_can_take_control(
    page: Page, server: Server, browser: Browser
) -> None:
    page.get_by_label("Your name").fill("Alice")
    page.get_by_role("button", name="Take control").click()
    expect(page.locator("#control")).to_have_text("control: Alice (you)", timeout=30000)
    with panel_page(browser, server.url, "test_lease_bob", show_3d=False) as bob:
        reason = bob.locator("#lease-reason")
        expect(reason).to_contain_text("Alice holds control", timeout=30000)
        take = bob.get_by_role("button", name="Take control")
        expect(take).to_be_disabled()
        # Alice changes nothing: her lease lapses LEASE_S after she took it, and Bob may take it
        expect(take).to_be_enabled(timeout=(LEASE_S + 45) * 1000)
        expect(reason).to_be_hidden()
        assert server.http.get("/api/health").json()["lease"] is None
        bob.get_by_label("Your name").fill("Bob")
        take.click()
        expect(bob.locator("#control")).to_have_text("control: Bob (you)", timeout=30000)
        # Alice's panel: her control lapsed, said in words; Bob holds it now, hers is read-only
        expect(page.locator("#run-message")).to_contain_text("Your control lapsed", timeout=30000)
        expect(page.locator("#control")).to_have_text("control: Bob", timeout=30000)
        expect(page.locator("#lease-reason")).to_contain_text("Bob holds control")
        expect(page.get_by_role("button", name="Take control")).to_be_disabled()
        bob.get_by_role("button", name="Release control").click()
        expect(page.locator("#control")).to_have_text("control: free", timeout=30000)
