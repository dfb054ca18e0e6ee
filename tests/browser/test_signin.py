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
        # a wrong token is said so, in words, and not kept
        expect(page.locator("#signin-message")).to_have_text("wrong token: not signed in", timeout=15000)
        expect(state).to_have_text("signed out: read-only", timeout=15000)
        assert page.evaluate("sessionStorage.getItem('smalab.token')") is None

        page.locator("#signin-token").fill(TOKEN)
        page.locator("#signin-button").click()
        expect(state).to_have_text("signed in", timeout=15000)
        expect(page.locator("#signin-message")).to_be_hidden()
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


def view_clients(server: Server) -> int:
    return int(server.http.get("/api/view").json()["clients"])


def wait_clients(server: Server, want: int, timeout_s: float = 120.0) -> int:
    deadline = time.monotonic() + timeout_s
    while view_clients(server) != want and time.monotonic() < deadline:
        time.sleep(0.2)
    return view_clients(server)


def test_the_3d_view_shows_only_when_signed_in(browser: Browser, server: Server) -> None:
    """The framed view (/view/, proxied viser) gets its cookie at sign-in: signed out, no frame
    and no view socket; signed in, viser's client in the frame connects through the proxy."""
    with panel_page(browser, server.url, "panel-signin-3d") as page:
        state = page.locator("#signin-state")
        expect(state).to_have_text("signed out: read-only", timeout=15000)
        frame = page.locator("#view3d")
        expect(frame).to_be_hidden()
        assert frame.get_attribute("src") in (None, "about:blank")
        assert wait_clients(server, 0) == 0
        page.locator("#signin-token").fill(TOKEN)
        page.locator("#signin-button").click()
        expect(state).to_have_text("signed in", timeout=15000)
        expect(frame).to_be_visible(timeout=15000)
        expect(frame).to_have_attribute("src", server.url + "/view/", timeout=15000)
        assert wait_clients(server, 1) == 1, "the framed view did not connect with the sign-in's cookie"
        assert TOKEN not in (frame.get_attribute("src") or "")
        page.locator("#signin-button").click()  # sign out: the view goes, its cookie too
        expect(state).to_have_text("signed out: read-only", timeout=15000)
        expect(frame).to_be_hidden(timeout=15000)
        assert wait_clients(server, 0) == 0
