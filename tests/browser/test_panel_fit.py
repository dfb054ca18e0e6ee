"""The Tune and Joints sections' geometry (panel review, session 6): at a phone's width a
listed gains preset leaves no sideways scroll and its Apply button on screen (it was cut, the
page 431 px wide at 390); at 1440 px their text is inset from the window's edge and their
fields no wider than a reading line (they ran 1440 px wide), as History and Calibration are."""

from __future__ import annotations

import json
from collections.abc import Iterator
from typing import Any

import pytest
from playwright.sync_api import Browser, Page, expect

from tests.browser.conftest import ARTIFACTS, ROOT
from tests.server import Server

pytestmark = pytest.mark.timeout(600)  # real servers and chromium; the machine may be busy
CANNULA = ROOT / "rigs" / "sim-cannula.toml"

# A preset as backend/instrument/tuning.py saves one after a search (the review's, its long name
# and provenance), written beside the server's runs: the presets list reads the folder.
PRESET = {
    "name": "tune-1-paper-1798135395",
    "controller": "paper",
    "gains": {"kp": 0.0123, "kd": 0.00456, "ki_coeff": 0.789, "kt": 0.0321},
    "predicted": {
        "objective": "rms",
        "found": {"median_C": 0.037, "worst_C": 0.041, "per_trajectory": []},
        "current": {"median_C": 0.065, "worst_C": 0.07, "per_trajectory": []},
        "holdout_found": None,
        "holdout_current": None,
    },
    "provenance": {
        "trajectories": ["paper-like steps, 35 to 60 °C", "steps"],
        "holdout": ["paper-like steps, 35 to 60 °C (300 s)"],
        "objective": "rms",
        "budget": 200,
        "robust": 1,
        "seed": 0,
        "calibration_version": None,
    },
}


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    assert (ROOT / "frontend" / "dist" / "index.html").exists(), "build the panel: ./scripts/setup"
    storage = tmp_path_factory.mktemp("fit")
    (storage / "gain_presets").mkdir()
    (storage / "gain_presets" / f"{PRESET['name']}.json").write_text(json.dumps(PRESET, indent=2))
    with Server(storage, speed=5.0) as srv:
        yield srv


def open_at(browser: Browser, url: str, width: int, height: int) -> Page:
    ctx = browser.new_context(viewport={"width": width, "height": height})
    ctx.add_init_script("localStorage.setItem('smalab.show3d', 'off')")
    pg = ctx.new_page()
    pg.goto(url + "/")
    expect(pg.get_by_text("connected", exact=True)).to_be_visible(timeout=15000)
    return pg


def shot(page: Page, name: str, selector: str) -> None:
    ARTIFACTS.mkdir(exist_ok=True)
    page.locator(selector).screenshot(path=str(ARTIFACTS / f"{name}.png"))


def boxes(page: Page, scope: str) -> dict[str, Any]:
    """Where the section's text starts (its heading's left), its widest field, its rightmost edge."""
    out: dict[str, Any] = page.evaluate(
        """(scope) => {
          const s = document.querySelector(scope);
          const h = s.querySelector("h2").getBoundingClientRect();
          const fields = [...s.querySelectorAll("select, input:not([type=file]), textarea")]
            .map((e) => e.getBoundingClientRect()).filter((r) => r.width > 0);
          return {left: h.left, widest: Math.max(...fields.map((r) => r.width)),
                  rightmost: Math.max(...fields.map((r) => r.right)), window: innerWidth};
        }""",
        scope,
    )
    return out


def test_a_listed_preset_fits_a_phone(browser: Browser, server: Server) -> None:
    page = open_at(browser, server.url, 390, 844)
    try:
        row = page.locator(f"#tune-presets tr[data-preset='{PRESET['name']}']")
        expect(row).to_contain_text("objective rms", timeout=15000)
        page.wait_for_timeout(500)
        scroll = page.evaluate("[document.documentElement.scrollWidth, document.body.scrollWidth]")
        assert max(scroll) <= 390, scroll  # was 431
        apply = row.get_by_role("button", name=f"Apply preset {PRESET['name']}")
        apply.scroll_into_view_if_needed()
        box = apply.bounding_box()
        assert box is not None and box["x"] >= 0 and box["x"] + box["width"] <= 390, box
        shot(page, "fit-phone-presets", "#tune-presets")
    finally:
        page.context.close()


def test_tune_is_inset_and_its_fields_a_reading_line_wide_on_a_desktop(
    browser: Browser, server: Server
) -> None:
    page = open_at(browser, server.url, 1440, 900)
    try:
        expect(page.locator("#tune-presets tbody tr")).to_have_count(1, timeout=15000)
        tune = boxes(page, "#tune")
        history = boxes(page, "#history")
        assert tune["left"] >= 12 and tune["left"] == pytest.approx(history["left"]), (tune, history)
        assert tune["widest"] <= 48 * 14 + 1, tune  # 48rem at 14 px (was 1440)
        assert tune["rightmost"] < tune["window"] - 12, tune
        page.locator("#tune").scroll_into_view_if_needed()
        shot(page, "fit-desktop-tune", "#tune")
    finally:
        page.context.close()


def test_joints_fields_are_a_reading_line_wide_on_a_desktop(
    browser: Browser, tmp_path_factory: pytest.TempPathFactory
) -> None:
    with Server(tmp_path_factory.mktemp("fit-joints"), speed=5.0, args=("--rig", str(CANNULA))) as srv:
        page = open_at(browser, srv.url, 1440, 900)
        try:
            expect(page.locator("#joints")).to_be_visible(timeout=15000)
            joints = boxes(page, "#joints")
            assert joints["left"] >= 12, joints
            assert joints["widest"] <= 48 * 14 + 1, joints  # the trajectory's textarea too
            page.locator("#joints").scroll_into_view_if_needed()
            shot(page, "fit-desktop-joints", "#joints")
        finally:
            page.context.close()
