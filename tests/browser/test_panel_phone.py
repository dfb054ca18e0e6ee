"""The panel at a phone's size (390x844) and at 1024x768 (issue 14 §1): no horizontal scroll,
a header that leaves the screen to the work, and no element printed over another, checked by
the elements' own geometry."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest
from playwright.sync_api import Browser, Page, expect

from tests.browser import panel_fixtures as fixtures
from tests.browser.conftest import ARTIFACTS
from tests.server import Server

server = fixtures.server  # the module's server

# Every visible leaf-ish control and block whose boxes must not overlap one another, per section.
OVERLAPS = """() => {
  const picks = "h1,h2,h3,label,button,select,input,textarea,table,form,.chart,iframe,p,ul,.pill,"
    + "fieldset,figure";
  const out = [];
  for (const scope of document.querySelectorAll("header, main > section, body > section")) {
    const els = [...scope.querySelectorAll(picks)].filter((e) => {
      const r = e.getBoundingClientRect();
      return r.width > 0 && r.height > 0 && getComputedStyle(e).visibility !== "hidden";
    });
    for (let i = 0; i < els.length; i++) for (let j = i + 1; j < els.length; j++) {
      const a = els[i], b = els[j];
      if (a.contains(b) || b.contains(a)) continue;
      const p = a.getBoundingClientRect(), q = b.getBoundingClientRect();
      const w = Math.min(p.right, q.right) - Math.max(p.left, q.left);
      const h = Math.min(p.bottom, q.bottom) - Math.max(p.top, q.top);
      const name = (e) => `${e.tagName}#${e.id}`;
      if (w > 1 && h > 1) out.push(`${scope.id || scope.tagName}: ${name(a)} over ${name(b)}`);
    }
  }
  return out;
}"""


@pytest.fixture(params=[(390, 844), (1024, 768)], ids=["phone", "1024x768"])
def sized(browser: Browser, server: Server, request: pytest.FixtureRequest) -> Iterator[tuple[Page, int]]:
    width, height = request.param
    ctx = browser.new_context(viewport={"width": width, "height": height})
    ctx.add_init_script("localStorage.setItem('smalab.show3d', 'off')")
    pg = ctx.new_page()
    pg.goto(server.url + "/")
    expect(pg.get_by_text("connected", exact=True)).to_be_visible(timeout=15000)
    expect(pg.locator("#cal-active")).not_to_have_text("—", timeout=15000)  # the calibration drawn
    pg.wait_for_timeout(500)
    yield pg, width
    ARTIFACTS.mkdir(exist_ok=True)
    pg.screenshot(path=str(ARTIFACTS / f"panel-{width}x{height}.png"), full_page=True)
    ctx.close()


def test_the_panel_fits_the_screen(sized: tuple[Page, int]) -> None:
    page, width = sized
    page.get_by_text("Polynomial editor").click()  # its fields too
    scroll: dict[str, Any] = page.evaluate(
        "({page: document.documentElement.scrollWidth, body: document.body.scrollWidth})"
    )
    assert scroll["page"] <= width and scroll["body"] <= width, scroll
    header = page.locator("header").bounding_box()
    assert header is not None
    assert header["height"] <= 130, header  # was 239 px at 390 wide
    overlaps: list[str] = page.evaluate(OVERLAPS)
    assert overlaps == [], overlaps[:10]
    expect(page.get_by_role("button", name="Emergency stop")).to_be_in_viewport()


def test_the_plots_shrink_with_the_window(browser: Browser, server: Server) -> None:
    """Loaded at 1440 wide, then the window made 1024 wide (a docked window, a tablet turned):
    the plots drawn at 1440 widened the page to 1340 px and cut off their right side."""
    ctx = browser.new_context(viewport={"width": 1440, "height": 900})
    ctx.add_init_script("localStorage.setItem('smalab.show3d', 'off')")
    page = ctx.new_page()
    try:
        page.goto(server.url + "/")
        expect(page.get_by_text("connected", exact=True)).to_be_visible(timeout=15000)
        page.set_viewport_size({"width": 1024, "height": 768})
        page.wait_for_function("document.documentElement.scrollWidth <= 1024", timeout=10000)
        chart = page.locator("#chart-temp").bounding_box()
        assert chart is not None and chart["x"] + chart["width"] <= 1024, chart
    finally:
        ctx.close()
