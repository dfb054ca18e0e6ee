"""The Gains section (issue 14 §4): it shows the gains in force from the loop's gains_applied
events (there is no gains poll: a change by another client shows by its event), both
controllers' gains are editable, and each field's range is the API's."""

from __future__ import annotations

import time

from playwright.sync_api import Page, expect

from tests.browser import panel_fixtures as fixtures
from tests.server import Server

server, page = fixtures.server, fixtures.page  # the module's server and page


def test_both_controllers_gains_from_their_events(page: Page, server: Server) -> None:
    kp = page.get_by_label("Kp", exact=True)
    expect(kp).to_have_value("55", timeout=15000)
    expect(page.get_by_text("connected", exact=True)).to_be_visible(timeout=15000)
    asked: list[str] = []
    page.on("request", lambda r: asked.append(r.url) if r.url.endswith("/api/gains") else None)
    # Another client's change: the panel learns it from the gains_applied event.
    assert server.http.patch("/api/gains", json={"paper": {"kp": 58}}).status_code == 200
    # By its event. Seen once with one core busy: 55 after 15 s. A race that gives it: the read at
    # its socket's connect, answered 55 before the change, reached the page after the event and
    # was shown over it (store.ts now drops a read older than an event; frontend/tests/store.test.ts).
    expect(kp).to_have_value("58", timeout=45000)
    page.wait_for_timeout(5000)  # the old poll asked every 2 s: 2 or 3 times in this
    # One read is the panel's own after a socket (re)connect (the page's first load on a busy
    # machine); a poll would be more.
    assert len(asked) <= 1, asked

    lead = page.get_by_label("Model lead", exact=True)
    before = server.http.get("/api/gains").json()["model"]["lead_s"]
    expect(lead).to_have_value(str(before))
    lead.fill("99")
    lead.press("Enter")
    expect(page.locator("#errors")).to_contain_text("Model lead must be between 0 and 5")
    assert server.http.get("/api/gains").json()["model"]["lead_s"] == before  # nothing sent
    lead.fill("0.5")
    lead.press("Enter")
    deadline = time.monotonic() + 30
    while server.http.get("/api/gains").json()["model"]["lead_s"] != 0.5 and time.monotonic() < deadline:
        time.sleep(0.1)
    assert server.http.get("/api/gains").json()["model"]["lead_s"] == 0.5
    expect(lead).to_have_value("0.5")
    server.http.patch("/api/gains", json={"paper": {"kp": 55}, "model": {"lead_s": before}})
    expect(kp).to_have_value("55", timeout=15000)
