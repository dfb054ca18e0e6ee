"""The panel's Tune section in a real browser (Debian's chromium, headless, Playwright)
against a real `smalab serve`: a short search started from the panel, its progress and
result, Apply (the gains in force change) and Dry run (a run with the found gains)."""

from __future__ import annotations

import json
from collections.abc import Iterator

import pytest
from playwright.sync_api import Browser, Page, expect

from tests.browser.conftest import ROOT, panel_page
from tests.server import Server

POLY6 = json.loads((ROOT / "examples" / "poly6_heating.json").read_text())
STEPS = json.loads((ROOT / "examples" / "steps_paper.json").read_text())


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    assert (ROOT / "frontend" / "dist" / "index.html").exists(), "build the panel: ./scripts/setup"
    with Server(tmp_path_factory.mktemp("tune"), speed=20.0) as srv:
        yield srv


@pytest.fixture
def page(browser: Browser, server: Server, request: pytest.FixtureRequest) -> Iterator[Page]:
    with panel_page(browser, server.url, request.node.name, show_3d=False) as pg:
        yield pg


def test_a_search_from_the_panel_shows_its_result_and_applies_it(page: Page, server: Server) -> None:
    poly = server.upload(POLY6)["id"]
    steps = server.upload(STEPS)["id"]
    section = page.get_by_label("Tune", exact=True)
    # Nothing picked: explained, nothing started.
    section.get_by_label("Budget (candidate gain sets)").fill("0")
    section.get_by_role("button", name="Start tuning").click()
    note = page.locator("#tune-note")
    expect(note).to_contain_text("pick at least one trajectory to tune on")
    expect(note).to_contain_text("budget must be a whole number")
    assert server.http.get("/api/tune/jobs/1").status_code == 404
    section.get_by_label("Trajectories to tune on").select_option(str(poly))
    section.get_by_label("Held out (reported, never searched)").select_option(str(steps))
    section.get_by_label("Budget (candidate gain sets)").fill("12")
    section.get_by_role("button", name="Start tuning").click()
    status = page.locator("#tune-status")
    expect(status).to_have_attribute("data-state", "done", timeout=240_000)
    expect(status).to_contain_text("of 12 candidates")
    expect(status).to_contain_text("Saved as preset tune-1-paper")
    result = page.get_by_label("Tuning result")
    expect(result).to_contain_text("searched: median over draws")
    expect(result).to_contain_text("held out: median")
    expect(result).to_contain_text("kp")
    job = server.http.get("/api/tune/jobs/1").json()
    found_kp = job["result"]["gains"]["kp"]
    page.get_by_role("button", name="Apply found gains").click()
    expect(note).to_contain_text("Applied the found paper gains")
    gains = server.http.get("/api/gains").json()
    assert gains["paper"]["kp"] == pytest.approx(found_kp)
    page.get_by_role("button", name="Dry run").click()
    expect(note).to_contain_text("Dry run")
    runs = server.http.get("/api/runs").json()
    assert runs["count"] >= 1
    server.http.post(f"/api/runs/{runs['data'][0]['id']}/stop")


def test_a_reloaded_panel_shows_the_latest_search_again(page: Page, server: Server) -> None:
    """A search started elsewhere (or before a reload) is followed after the reload, and once
    done its result stays after the next: the status, the before/after table, Apply."""
    poly = server.upload(POLY6)["id"]
    r = server.http.post("/api/tune", json={"trajectory_ids": [poly], "budget": 6})
    assert r.status_code == 202, r.text
    jid = r.json()["id"]
    page.reload()
    status = page.locator("#tune-status")
    expect(status).to_contain_text(f"Tuning {jid}:", timeout=15000)
    expect(status).to_have_attribute("data-state", "done", timeout=240_000)  # followed, no click
    page.reload()
    expect(status).to_have_attribute("data-state", "done", timeout=15000)
    expect(status).to_contain_text(f"Tuning {jid}: done")
    expect(status).to_contain_text(f"Saved as preset tune-{jid}-paper")
    expect(page.get_by_label("Tuning result")).to_contain_text("kp")
    expect(page.get_by_role("button", name="Apply found gains")).to_be_enabled()
    expect(page.locator("#tune-save")).to_be_enabled()  # Save as preset (the Controls have one too)
