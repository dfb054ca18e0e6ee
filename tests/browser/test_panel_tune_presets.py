"""The Tune section's presets in a real browser (Debian's chromium, Playwright) against a
real `smalab serve`: progress before the first generation ends, Save as preset with a
typed name (a bad or taken name refused in words, nothing saved), the server's presets
listed with their provenance, and Apply per preset (the gains in force change)."""

from __future__ import annotations

import json
from collections.abc import Iterator

import pytest
from playwright.sync_api import Browser, Page, expect

from tests.browser.conftest import ROOT, panel_page
from tests.server import Server

POLY6 = json.loads((ROOT / "examples" / "poly6_heating.json").read_text())


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    assert (ROOT / "frontend" / "dist" / "index.html").exists(), "build the panel: ./scripts/setup"
    with Server(tmp_path_factory.mktemp("tune-presets"), speed=20.0) as srv:
        yield srv


@pytest.fixture
def page(browser: Browser, server: Server, request: pytest.FixtureRequest) -> Iterator[Page]:
    with panel_page(browser, server.url, request.node.name, show_3d=False) as pg:
        yield pg


def test_a_result_saved_under_a_typed_name_is_listed_and_applied(page: Page, server: Server) -> None:
    poly = server.upload(POLY6)["id"]
    section = page.get_by_label("Tune", exact=True)
    section.get_by_label("Trajectories to tune on").select_option(str(poly))
    section.get_by_label("Budget (candidate gain sets)").fill("8")
    section.get_by_role("button", name="Start tuning").click()
    # Before the first generation ends: an indeterminate bar and the seconds so far
    # (set together, from the job's first answer, evaluations 0).
    page.wait_for_function(
        """() => document.querySelector('#tune-status').textContent
                   .includes('Evaluating the first generation')
                 && !document.querySelector('#tune-progress').hasAttribute('value')""",
        timeout=30_000,
    )
    status = page.locator("#tune-status")
    expect(status).to_have_attribute("data-state", "done", timeout=240_000)
    expect(status).not_to_contain_text("Evaluating the first generation")
    assert page.locator("#tune-progress").get_attribute("value") == "1"
    job = server.http.get("/api/tune/jobs/1").json()
    auto = job["preset"]
    presets = page.get_by_label("Gains presets")
    expect(presets.locator(f"tr[data-preset='{auto}']")).to_contain_text("objective rms")

    note = page.locator("#tune-note")
    name_box = section.get_by_label("Preset name")
    save = section.get_by_role("button", name="Save as preset")
    name_box.fill("bad name!")
    save.click()
    expect(note).to_contain_text("a preset name is 1-64 letters")
    assert len(server.http.get("/api/tune/presets").json()) == 1
    name_box.fill("poly6-fast")
    save.click()
    expect(note).to_contain_text("Saved as preset poly6-fast")
    row = presets.locator("tr[data-preset='poly6-fast']")
    expect(row).to_contain_text("paper")
    expect(row).to_contain_text("6th-order")  # the searched trajectory's name, in the provenance
    expect(row).to_contain_text("budget 8")
    saved = server.http.get("/api/tune/presets/poly6-fast").json()
    assert saved["gains"] == job["result"]["gains"] and saved["provenance"]["saved_from"] == auto
    # Taken: refused in words, the saved one unchanged.
    name_box.fill("poly6-fast")
    save.click()
    expect(note).to_contain_text("exists already")
    assert len(server.http.get("/api/tune/presets").json()) == 2

    # Apply per preset: the gains in force become the preset's.
    r = server.http.patch("/api/gains", json={"paper": {"kp": 10.0}})
    assert r.status_code == 200, r.text
    row.get_by_role("button", name="Apply preset poly6-fast").click()
    expect(note).to_contain_text("Applied preset poly6-fast")
    gains = server.http.get("/api/gains").json()
    assert gains["paper"]["kp"] == pytest.approx(saved["gains"]["kp"])


def test_bad_preset_requests_are_refused(server: Server) -> None:
    for jid, body, code in (
        (999, {"name": "x"}, 404),
        (1, {"name": ""}, 422),
        (1, {"name": ".hidden"}, 422),
        (1, {"name": "a/b"}, 422),
        (1, {"name": "x" * 65}, 422),
        (1, {"name": "ok", "extra": 1}, 422),
    ):
        before = server.http.get("/api/tune/presets").json()
        r = server.http.post(f"/api/tune/jobs/{jid}/preset", json=body)
        assert r.status_code == code, (body, r.text)
        assert "detail" in r.json()
        assert server.http.get("/api/tune/presets").json() == before
