"""The 3D view's defaults (issue 14 §3): off where WebGL is drawn in software (headless chromium
here: SwiftShader, or none), said in words with a button to show it anyway (then remembered);
a colour legend for temperature with the scale the view uses (GET /api/view)."""

from __future__ import annotations

from playwright.sync_api import Browser, expect

from tests.browser import panel_fixtures as fixtures
from tests.browser.conftest import ARTIFACTS
from tests.server import Server

server = fixtures.server  # the module's server


def test_software_webgl_starts_the_3d_view_off_with_a_way_to_show_it(
    browser: Browser, server: Server
) -> None:
    ctx = browser.new_context(viewport={"width": 1400, "height": 1000})  # no choice stored
    try:
        page = ctx.new_page()
        page.goto(server.url + "/")
        expect(page.get_by_text("connected", exact=True)).to_be_visible(timeout=15000)
        frame = page.locator("#view3d")
        expect(frame).to_have_attribute("data-webgl", "software")
        expect(page.get_by_label("Show 3D view")).not_to_be_checked()
        expect(frame).to_be_hidden()
        note = page.locator("#view3d-note")
        expect(note).to_be_visible()
        expect(note).to_contain_text("The 3D view is off: this browser ")
        scale = server.http.get("/api/view").json()["colour_scale"]
        legend = page.get_by_role("group", name="3D view colour legend")
        expect(legend).to_contain_text(f"{scale['cold_C']:.1f} °C (the rig's ambient)")
        expect(legend).to_contain_text(f"{scale['hot_C']:.1f} °C and above")
        cold, hot = scale["cold_C"], scale["hot_C"]
        colours = f"blue at {cold:.1f} °C, white at {(cold + hot) / 2:.1f} °C, red at {hot:.1f} °C and above"
        expect(legend.get_by_role("img")).to_have_attribute(
            "aria-label", f"wire colour by temperature: {colours}"
        )
        page.get_by_role("button", name="Show the 3D view anyway").click()
        expect(page.get_by_label("Show 3D view")).to_be_checked()
        expect(frame).to_have_attribute("src", server.url + "/view/", timeout=30000)
        expect(note).to_be_hidden()
        page.reload()  # the choice is remembered
        expect(page.get_by_label("Show 3D view")).to_be_checked(timeout=15000)
        page.get_by_label("Show 3D view").uncheck()  # leave the CPU to the others
        expect(frame).to_be_hidden()
        expect(note).to_be_visible()
        ARTIFACTS.mkdir(exist_ok=True)
        page.screenshot(path=str(ARTIFACTS / "panel-view3d-default.png"))
    finally:
        ctx.close()
