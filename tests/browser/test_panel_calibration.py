"""The panel's calibration section in a real browser (Debian's chromium, headless,
Playwright) against a real `smalab serve` at 20x: a short thermal calibration
started from the panel, its fit, figures and versions, and the stress plot.
Screenshots go to test-artifacts/."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from playwright.sync_api import Browser, Page, expect

from tests.browser.conftest import ROOT, panel_page
from tests.server import Server


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    assert (ROOT / "frontend" / "dist" / "index.html").exists(), "build the panel: ./scripts/setup"
    # 50x speed with chromium drawing starves the loop on 2 cores (its watchdog trips): 20x
    with Server(tmp_path_factory.mktemp("calibration"), speed=20.0) as srv:
        yield srv


@pytest.fixture
def page(browser: Browser, server: Server, request: pytest.FixtureRequest) -> Iterator[Page]:
    with panel_page(browser, server.url, request.node.name, show_3d=False) as pg:
        expect(pg.get_by_label("Show 3D view")).not_to_be_checked()
        yield pg


def runs(server: Server) -> int:
    return int(server.http.get("/api/runs").json()["count"])


def test_bad_plans_are_explained_and_start_nothing(page: Page, server: Server) -> None:
    before = runs(server)
    page.get_by_label("Pulse widths (ms").fill("10, 0, abc")
    page.get_by_label("Hold each width (s)").fill("forty")
    page.get_by_role("button", name="Start calibration").click()
    problems = page.get_by_label("Calibration problems")
    expect(problems).to_contain_text("width 2 (0 ms) must be more than 0 and at most 200 ms")
    expect(problems).to_contain_text('width 3: "abc" is not a number')
    expect(problems).to_contain_text('hold time: "forty" is not a number')
    page.get_by_label("Pulse widths (ms").fill("10, 250")
    page.get_by_label("Hold each width (s)").fill("40")
    page.get_by_label("Cool after each width (s)").fill("5")
    page.get_by_role("button", name="Start calibration").click()
    expect(problems).to_contain_text("width 2 (250 ms)")
    expect(problems).to_contain_text("cool time must be between 10 and 1200 s")
    assert runs(server) == before

    # What only the backend can know comes back in its words: a tripped rig.
    server.http.post("/api/estop")
    try:
        page.get_by_label("Pulse widths (ms").fill("10, 40")
        page.get_by_label("Cool after each width (s)").fill("40")
        page.get_by_role("button", name="Start calibration").click()
        expect(problems).to_contain_text("reset first")
        expect(problems).not_to_contain_text("cool time")
    finally:
        server.http.post("/api/reset")
    assert runs(server) == before
    assert server.http.get("/api/calibration").json()["version"] is None


def test_thermal_calibration_from_the_panel(page: Page, server: Server) -> None:
    expect(page.locator("#cal-active")).to_have_text("rig file values", timeout=10000)
    page.get_by_label("Pulse widths (ms").fill("10, 40, 120")
    page.get_by_label("Hold each width (s)").fill("40")
    page.get_by_label("Cool after each width (s)").fill("40")
    page.get_by_role("button", name="Start calibration").click()
    job = page.locator("#cal-job")
    expect(job).to_contain_text("of 250 s", timeout=5000)  # queued or running, with its length
    expect(page.get_by_label("Calibration problems")).to_be_empty()
    # The run is an open-loop run like any other: in the live plots and the run table.
    page.wait_for_function("Number(document.querySelector('#chart-temp').dataset.samples) > 100")
    row = page.locator("#runs tr", has=page.get_by_role("cell", name="thermal calibration", exact=True))
    expect(row).to_have_count(1, timeout=5000)
    # Force sensing: σ where the wire is in its transformation (gaps elsewhere).
    page.wait_for_function(
        "Number(document.querySelector('#chart-stress').dataset.sensed) > 0", timeout=20000
    )

    expect(job).to_have_attribute("data-state", "done", timeout=60000)
    expect(job).to_contain_text("version 1 is now in use")
    expect(page.locator("#cal-active")).to_have_text("version 1")
    thermal = page.get_by_label("Thermal fit")
    a2 = thermal.locator("tr", has=page.get_by_text("a2 (cooling rate)"))
    expect(a2).to_contain_text("±")
    expect(a2).to_contain_text("1/s")
    expect(thermal).to_contain_text("sensor lag")
    expect(thermal).to_contain_text("Eq. 13 slope")

    figures = page.get_by_label("Calibration figures").locator("img")
    expect(figures).to_have_count(3)
    for name in ("fig9.png", "fig11.png", "fig12.png"):
        img = page.locator(f'#cal-figures img[src$="/{name}"]')
        img.scroll_into_view_if_needed()
        page.wait_for_function(
            "img => img.complete && img.naturalWidth > 0", arg=img.element_handle(), timeout=10000
        )
        assert img.locator("xpath=..").get_attribute("href") == img.get_attribute("src")  # full size
    versions = page.get_by_label("Calibration versions")
    expect(versions.locator("tbody tr")).to_have_count(1)
    expect(versions.get_by_role("button", name="In use")).to_be_disabled()

    # The stress plot: force sensing, with its unit (the axes are drawn; the legend is text).
    stress = page.locator("#chart-stress")
    expect(stress).to_contain_text("force sensing (σ from encoder strain and T)")
    expect(stress).to_contain_text("σ wire 0 (MPa)")
    expect(stress).to_contain_text("σ + 1 sd (MPa)")
    assert int(stress.get_attribute("data-points") or 0) > 0

    page.get_by_role("button", name="Use rig file values").click()
    expect(page.locator("#cal-active")).to_have_text("rig file values")
    assert server.http.get("/api/calibration").json()["version"] is None
    expect(page.get_by_label("Thermal fit")).to_contain_text("rig file's thermal values")
    versions.get_by_role("button", name="Use", exact=True).click()
    expect(page.locator("#cal-active")).to_have_text("version 1")
    assert server.http.get("/api/calibration").json()["version"] == 1


def test_constitutive_fit_from_a_run(page: Page, server: Server) -> None:
    done = [r for r in server.http.get("/api/runs").json()["data"] if r["state"] == "complete"]
    if not done:  # run alone: heat the wire through its transformation first (over the API)
        ramp = server.upload({"kind": "table", "t_s": [0, 20, 420, 480], "values": [30, 30, 75, 75]})
        done = [server.wait_run(server.start_run(ramp["id"], controller="model")["id"], 60)]
        assert done[0]["state"] == "complete", done[0]["reason"]
        page.reload()
        expect(page.get_by_text("connected", exact=True)).to_be_visible(timeout=15000)
    page.get_by_label("Run to fit").select_option(str(done[-1]["id"]))
    page.get_by_role("button", name="Fit constitutive").click()
    result = page.locator("#cal-fit-result")
    expect(result).to_contain_text("fits better", timeout=20000)
    table = page.get_by_label("Constitutive fit")
    expect(table).to_be_visible()
    for name in ("A_s", "A_f", "eps_L", "C_A"):
        expect(table.get_by_role("rowheader", name=name, exact=True)).to_be_visible()
    expect(table).to_contain_text("°C")
    expect(page.locator('#cal-figures img[src$="/fig7.png"]')).to_have_count(1)
    version = server.http.get("/api/calibration").json()["version"]
    expect(page.locator("#cal-active")).to_have_text(f"version {version}")
