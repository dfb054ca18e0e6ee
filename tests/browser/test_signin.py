"""The panel's token sign-in in chromium, against a server bound beyond 127.0.0.1 with a token
(127.0.0.2: the loopback range, so it stays on this machine; the token is enforced because the
server has one)."""

from __future__ import annotations

import time
from collections.abc import Iterator

import pytest
from playwright.sync_api import Browser, expect

from tests.browser.conftest import panel_page
from tests.server import Server

TOKEN = "panel-sign-in-token-0123456789"


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    with Server(
        tmp_path_factory.mktemp("signin"), speed=5.0, host="127.0.0.2", SMALAB_AUTH_TOKEN=TOKEN
    ) as srv:
        yield srv


def kp(server: Server) -> float:
    return float(server.http.get("/api/gains").json()["paper"]["kp"])


def test_sign_in_sends_the_token_and_signed_out_is_read_only(browser: Browser, server: Server) -> None:
    with panel_page(browser, server.url, "panel-signin", show_3d=False) as page:
        state = page.locator("#signin-state")
        expect(state).to_have_text("signed out: read-only", timeout=15000)
        before = kp(server)
        field = page.get_by_label("Kp", exact=True)
        field.fill("61")
        field.press("Enter")
        expect(page.locator("#errors")).to_contain_text("Bearer", timeout=15000)
        assert kp(server) == before  # refused: signed out

        page.locator("#signin-token").fill("not-the-token-at-all")
        page.locator("#signin-button").click()
        expect(state).to_have_text("signed out: read-only", timeout=15000)  # a wrong token is not kept

        page.locator("#signin-token").fill(TOKEN)
        page.locator("#signin-button").click()
        expect(state).to_have_text("signed in", timeout=15000)
        assert page.evaluate("sessionStorage.getItem('smalab.token')") == TOKEN
        assert TOKEN not in page.url
        field.fill("62")
        field.press("Enter")
        deadline = time.monotonic() + 60
        while kp(server) != 62 and time.monotonic() < deadline:
            time.sleep(0.2)
        assert kp(server) == 62

        page.reload()  # kept for the tab
        expect(state).to_have_text("signed in", timeout=15000)
        page.locator("#signin-button").click()
        expect(state).to_have_text("signed out: read-only", timeout=15000)
        assert page.evaluate("sessionStorage.getItem('smalab.token')") is None
