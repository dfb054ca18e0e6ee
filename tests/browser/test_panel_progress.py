"""Progress in words and numbers (issue 14 §3): a run's phase, "t of T s" and the wall-clock
time left at the rig clock's speed; a calibration job's segment k of n, its width and time left;
and a finished calibration said to be in use, with one click back to what was in use before."""

from __future__ import annotations

import re
from collections.abc import Iterator

import pytest
from playwright.sync_api import Browser, Page, expect

from tests.browser.conftest import ROOT, panel_page
from tests.server import Server


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    assert (ROOT / "frontend" / "dist" / "index.html").exists(), "build the panel: ./scripts/setup"
    with Server(tmp_path_factory.mktemp("progress"), speed=20.0) as srv:  # as test_panel_calibration
        yield srv


@pytest.fixture
def page(browser: Browser, server: Server, request: pytest.FixtureRequest) -> Iterator[Page]:
    with panel_page(browser, server.url, request.node.name, show_3d=False) as pg:
        yield pg
    server.http.post("/api/estop")
    server.http.post("/api/reset")


def test_a_run_says_its_phase_time_and_time_left(page: Page, server: Server) -> None:
    traj = server.upload({"kind": "steps", "name": "hold", "steps": [{"T_C": 45, "hold_s": 600}]})
    run = server.start_run(traj["id"], preheat=True)
    progress = page.locator("#progress")
    pattern = re.compile(
        rf"Run {run['id']} is running: tracking, t = (\d+\.\d) of 600\.0 s; about (\d+) (s|min)"
    )
    expect(progress).to_have_text(pattern, timeout=60000)
    m = pattern.search(progress.inner_text())
    assert m is not None
    assert 0 <= float(m.group(1)) < 600
    expect(progress).to_contain_text("left at ")  # the sim clock's speed (about 20x)
    server.http.post(f"/api/runs/{run['id']}/stop")
    expect(progress).to_have_text("No run.", timeout=30000)


def test_a_calibration_job_says_its_segment_and_offers_the_way_back(page: Page, server: Server) -> None:
    expect(page.locator("#cal-active")).to_have_text("rig file values", timeout=10000)
    page.get_by_label("Pulse widths (ms").fill("10, 40, 120")
    page.get_by_label("Hold each width (s)").fill("40")
    page.get_by_label("Cool after each width (s)").fill("40")
    page.get_by_role("button", name="Start calibration").click()
    job = page.locator("#cal-job")
    expect(job).to_have_text(
        re.compile(r"segment [123] of 3, (10|40|120) ms \(x = [\d.]+ A²\) .*t = \d+ of 250 s; about .* left"),
        timeout=30000,
    )
    expect(job).to_have_attribute("data-state", "done", timeout=90000)
    expect(job).to_contain_text("version 1 is now in use")
    expect(job).to_contain_text("It was the rig file values until now; the next run uses version 1.")
    expect(page.locator("#cal-active")).to_have_text("version 1")
    page.get_by_role("button", name="Go back to the rig file values (undo calibration version 1)").click()
    expect(page.locator("#cal-active")).to_have_text("rig file values", timeout=15000)
    assert server.http.get("/api/calibration").json()["version"] is None
    expect(page.get_by_role("button", name=re.compile("^Go back to"))).to_have_count(0, timeout=15000)
