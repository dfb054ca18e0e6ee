"""Accessibility (issue 14 §4): the status region announces changes of state only (a run
started, a trip, the run's end, re-armed), not the loop's figures every second; the plots have a
text alternative (current values and a data table); while another client holds control the
controls that need it are disabled with the reason shown, and the holder is named as its user
chose."""

from __future__ import annotations

import re

from playwright.sync_api import Browser, Page, expect

from tests.browser import panel_fixtures as fixtures
from tests.browser.conftest import panel_page
from tests.server import Server

server, page = fixtures.server, fixtures.page  # the module's server and page


def count(page: Page) -> int:
    return int(page.locator("#announce").get_attribute("data-count") or 0)


def test_the_status_region_says_changes_of_state_only(page: Page, server: Server) -> None:
    announce = page.get_by_role("log", name="Changes of state")
    last = announce.locator("p").last
    expect(announce).to_have_attribute("aria-live", "polite")
    assert page.locator("#status").get_attribute("aria-live") is None  # the pills change every second
    # idle: the loop pill keeps changing, the status region says nothing
    before = count(page)
    loop_text = page.locator("#loop").inner_text()
    page.wait_for_function(f"document.querySelector('#loop').textContent !== {loop_text!r}", timeout=30000)
    page.wait_for_timeout(3000)
    assert count(page) == before

    traj = server.upload({"kind": "steps", "name": "hold", "steps": [{"T_C": 42, "hold_s": 600}]})
    rid = server.start_run(traj["id"])["id"]
    expect(last).to_have_text(f"Run {rid} started.", timeout=30000)
    started = count(page)
    page.wait_for_timeout(3000)  # running: its progress changes every second, nothing is said
    assert count(page) == started
    page.get_by_role("button", name="Emergency stop").click()
    # the trip and the run's end: said together or one after the other (the health and the runs
    # list come separately)
    expect(announce).to_contain_text(f"Run {rid} ended: tripped", timeout=30000)
    expect(announce).to_contain_text("Safety tripped: ")
    page.get_by_role("button", name="Reset", exact=True).click()
    expect(last).to_have_text("Safety armed again.", timeout=30000)


def test_the_plots_have_a_text_alternative(page: Page, server: Server) -> None:
    traj = server.upload({"kind": "steps", "name": "short", "steps": [{"T_C": 40, "hold_s": 10}]})
    rid = server.start_run(traj["id"])["id"]
    assert server.wait_run(rid)["state"] == "complete"
    page.get_by_role("button", name="The plots as text").click()
    values = page.get_by_role("list", name="Current values")
    expect(values).to_contain_text(
        re.compile(r"Temperature — wire 0 reference \(°C\): [\d.]+ at t = [\d.]+ s")
    )
    table = page.get_by_role("table", name="Plotted data")
    expect(table.get_by_role("columnheader", name="t (s)")).to_be_visible()
    expect(table.get_by_role("columnheader", name="wire 0 measured (°C)")).to_be_visible()
    expect(page.locator("#chart-table-note")).to_contain_text("plotted rows")
    n = page.evaluate("window.__smalab.plot('temp').data[0].length")
    rows = table.locator("tbody tr").count()
    assert n > 0 and 0 < rows <= min(n, 201)
    page.get_by_label("Plot to tabulate").select_option("width")
    expect(table.get_by_role("columnheader", name="wire 0 width (ms)")).to_be_visible()


def test_another_clients_control_disables_the_controls_with_the_reason(
    page: Page, server: Server, browser: Browser
) -> None:
    take = page.get_by_role("button", name="Take control")
    take.click()  # no name yet: refused in words, nothing taken
    expect(page.locator("#errors")).to_contain_text("type your name first")
    assert server.http.get("/api/health").json()["lease"] is None
    page.get_by_label("Your name").fill("Ann at the bench")
    take.click()
    expect(page.locator("#control")).to_have_text("control: Ann at the bench (you)", timeout=30000)
    assert server.http.get("/api/health").json()["lease"]["holder"] == "Ann at the bench"
    expect(page.get_by_label("Kp", exact=True)).to_be_enabled()
    with panel_page(browser, server.url, "test_access_watcher", show_3d=False) as other:
        expect(other.locator("#control")).to_have_text("control: Ann at the bench", timeout=30000)
        reason = other.locator("#lease-reason")
        expect(reason).to_be_visible()
        expect(reason).to_contain_text("Ann at the bench holds control")
        for name in ("Start", "Stop", "Reset", "Take control"):
            expect(other.get_by_role("button", name=name, exact=True)).to_be_disabled()
        expect(other.get_by_label("Kp", exact=True)).to_be_disabled()
        expect(other.get_by_role("button", name="Start calibration")).to_be_disabled()
        expect(other.get_by_role("button", name="Emergency stop")).to_be_enabled()
        described = other.locator("#operate-run").get_attribute("aria-describedby")
        assert described == "lease-reason"
        page.get_by_role("button", name="Release control").click()
        expect(reason).to_be_hidden(timeout=30000)
        expect(other.get_by_label("Kp", exact=True)).to_be_enabled()
        expect(other.get_by_role("button", name="Take control")).to_be_enabled()
