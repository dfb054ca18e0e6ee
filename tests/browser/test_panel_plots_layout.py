"""The plots' layout and theme (issue 14 §2): show/hide, reorder and size the plots, kept in
the browser and restored after a reload; a dark theme that follows prefers-color-scheme, and
a switch that overrides it; an empty plot keeps its axes."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from playwright.sync_api import Browser, Page, expect

from tests.browser import panel_fixtures as fixtures
from tests.browser.conftest import ARTIFACTS
from tests.server import Server

server, page = fixtures.server, fixtures.page  # the module's server and page


def plot_order(page: Page) -> list[str]:
    ids: list[str] = page.evaluate(
        "Array.from(document.querySelectorAll('#plots > .chart')).filter((e) => !e.hidden).map((e) => e.id)"
    )
    return ids


def test_the_layout_is_arranged_and_restored_after_a_reload(page: Page) -> None:
    assert plot_order(page) == ["chart-temp", "chart-error", "chart-width", "chart-strain", "chart-stress"]
    page.get_by_text("Plot layout").click()
    page.get_by_label("Show Tracking error").uncheck()
    page.get_by_role("button", name="Move Stress up").click()
    page.get_by_label("Pulse width height").select_option("300")
    expected = ["chart-temp", "chart-width", "chart-stress", "chart-strain"]
    assert plot_order(page) == expected
    expect(page.locator("#chart-error")).to_be_hidden()
    height = page.evaluate("document.querySelector('#chart-width .u-over').clientHeight")
    assert height > 200, height  # the plot area of a 300 px plot
    page.reload()
    expect(page.get_by_text("connected", exact=True)).to_be_visible(timeout=15000)
    assert plot_order(page) == expected  # restored from the browser's storage
    expect(page.locator("#chart-error")).to_be_hidden()
    assert page.evaluate("document.querySelector('#chart-width .u-over').clientHeight") == height
    page.get_by_text("Plot layout").click()
    expect(page.get_by_label("Show Tracking error")).not_to_be_checked()
    page.evaluate("localStorage.removeItem('smalab.plotLayout')")  # the next test's default


@pytest.fixture
def dark_page(browser: Browser, server: Server) -> Iterator[Page]:
    ctx = browser.new_context(viewport={"width": 1400, "height": 1000}, color_scheme="dark")
    ctx.add_init_script("localStorage.setItem('smalab.show3d', 'off')")
    pg = ctx.new_page()
    errors: list[str] = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.goto(server.url + "/")
    expect(pg.get_by_text("connected", exact=True)).to_be_visible(timeout=15000)
    yield pg
    ARTIFACTS.mkdir(exist_ok=True)
    pg.screenshot(path=str(ARTIFACTS / "panel-dark.png"), full_page=True)
    ctx.close()
    assert not errors, errors


def background(page: Page, selector: str) -> str:
    c: str = page.evaluate(f"getComputedStyle(document.querySelector('{selector}')).backgroundColor")
    return c


def test_the_dark_theme_follows_the_system_and_the_switch_overrides_it(dark_page: Page) -> None:
    page = dark_page
    expect(page.locator("html")).to_have_attribute("data-theme", "dark")
    page.screenshot(path=str(ARTIFACTS / "panel-dark-system.png"))
    assert background(page, "body") == "rgb(18, 22, 27)"
    assert background(page, "#chart-temp") == "rgb(27, 33, 41)"
    axis = page.evaluate("getComputedStyle(document.documentElement).getPropertyValue('--plot-text').trim()")
    assert axis == "#d5dae1"
    theme = page.get_by_label("Theme")
    theme.select_option("light")
    expect(page.locator("html")).to_have_attribute("data-theme", "light")
    assert background(page, "#chart-temp") == "rgb(255, 255, 255)"
    page.reload()  # the choice is kept
    expect(page.locator("html")).to_have_attribute("data-theme", "light")
    page.get_by_label("Theme").select_option("system")
    expect(page.locator("html")).to_have_attribute("data-theme", "dark")


def test_an_empty_plot_keeps_its_axes(page: Page, server: Server) -> None:
    traj = server.upload({"kind": "steps", "steps": [{"T_C": 40, "hold_s": 1}]})
    run = server.start_run(traj["id"])
    server.wait_run(run["id"], timeout_s=120)
    page.reload()
    expect(page.get_by_text("connected", exact=True)).to_be_visible(timeout=15000)
    # Its stress not to be had (as for a run with no data): the stress plot stays empty, with axes.
    page.route("**/api/runs/*/stress", lambda route: route.fulfill(status=404, body="{}"))
    page.get_by_role("button", name=f"Open run {run['id']}").click()
    expect(page.locator("#viewing")).to_contain_text(f"Showing run {run['id']}", timeout=30000)
    expect(page.locator("#chart-stress")).to_have_attribute("data-points", "0")
    c = page.evaluate("window.__smalab.cursor('stress')")
    assert c["min"] is not None and c["max"] is not None and c["max"] > c["min"], c
