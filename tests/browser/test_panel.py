"""The panel in a real browser: Debian's chromium, headless, driven by
Playwright, against a real `smalab serve`. Screenshots go to test-artifacts/."""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from playwright.sync_api import Browser, Page, expect

from tests.browser.conftest import ARTIFACTS, ROOT, panel_page
from tests.server import Server

POLY = {
    "kind": "polynomial",
    "name": "rising polynomial",
    "coefficients": [36, 0.05],
    "duration_s": 200,
    "sample_s": 2,
}


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    assert (ROOT / "frontend" / "dist" / "index.html").exists(), "build the panel: ./scripts/setup"
    # 5x real time: quick, and light enough that a 2-core machine running the
    # browser too does not stall the loop (a stall over 50 ms trips the rig).
    with Server(tmp_path_factory.mktemp("panel"), speed=5.0) as srv:
        yield srv


@pytest.fixture
def page(browser: Browser, server: Server, request: pytest.FixtureRequest) -> Iterator[Page]:
    with panel_page(browser, server.url, request.node.name) as pg:
        if "3d" not in request.node.name:
            # Headless chromium draws the 3D view's WebGL in software, which starves a
            # 2-core machine; the tests that are not about it switch it off.
            pg.get_by_label("Show 3D view").uncheck()
        yield pg
    server.http.post("/api/estop")  # leave the rig idle for the next test
    server.http.post("/api/reset")


def samples(page: Page, chart: str) -> int:
    return int(page.locator(f"#{chart}").get_attribute("data-samples") or 0)


def test_panel_loads_with_its_controls(page: Page) -> None:
    expect(page).to_have_title("SMA Lab")
    for name in ("Start", "Stop", "Emergency stop", "Reset"):
        expect(page.get_by_role("button", name=name, exact=True)).to_be_visible()
    for name in ("Kp", "KD", "KI", "KT"):
        expect(page.get_by_label(name, exact=True)).to_have_value(
            {"Kp": "55", "KD": "45000", "KI": "0.0001", "KT": "700"}[name]
        )
    expect(page.get_by_label("Trajectory file")).to_be_attached()
    expect(page.locator("#loop")).to_contain_text("500 Hz")


def test_upload_preview_run_tune_and_stop(page: Page, server: Server, tmp_path: Path) -> None:
    f = tmp_path / "poly.json"
    f.write_text(json.dumps(POLY))
    page.get_by_label("Trajectory file").set_input_files(str(f))
    expect(page.locator("#selected")).to_contain_text("rising polynomial")
    page.wait_for_function("Number(document.querySelector('#preview').dataset.points) > 50")

    page.get_by_role("button", name="Start", exact=True).click()
    expect(page.locator("#progress")).to_contain_text("is running", timeout=10000)
    page.wait_for_function("Number(document.querySelector('#chart-temp').dataset.samples) > 100")
    first = samples(page, "chart-temp")
    deadline = time.monotonic() + 5
    while samples(page, "chart-temp") <= first + 200 and time.monotonic() < deadline:
        time.sleep(0.1)
    health = server.http.get("/api/health").json()
    assert samples(page, "chart-temp") > first + 200, health  # the plots' data grow

    kp = page.get_by_label("Kp", exact=True)
    kp.fill("60")
    kp.press("Enter")
    deadline = time.monotonic() + 5
    while server.http.get("/api/gains").json()["paper"]["kp"] != 60 and time.monotonic() < deadline:
        time.sleep(0.1)
    assert server.http.get("/api/gains").json()["paper"]["kp"] == 60

    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "panel-mid-run.png"), full_page=False)

    page.get_by_role("button", name="Emergency stop").click()
    expect(page.locator("#trip")).to_contain_text("emergency stop", timeout=5000)
    assert server.http.get("/api/health").json()["safety"]["tripped"]
    page.get_by_role("button", name="Reset", exact=True).click()
    expect(page.locator("#trip")).to_be_hidden(timeout=5000)
    server.http.patch("/api/gains", json={"paper": {"kp": 55}})


def test_bad_file_is_explained_in_words(page: Page, tmp_path: Path) -> None:
    f = tmp_path / "bad.csv"
    f.write_text("t_s,T_C\n0,40\n2,oops\n")
    page.get_by_label("Trajectory file").set_input_files(str(f))
    expect(page.locator("#errors")).to_contain_text("line 3")
    f2 = tmp_path / "hot.json"
    f2.write_text(json.dumps({"kind": "steps", "steps": [{"T_C": 120, "hold_s": 5}]}))
    page.get_by_label("Trajectory file").set_input_files(str(f2))
    expect(page.locator("#errors")).to_contain_text("above the rig's limit")


def test_polynomial_editor_shows_errors_before_a_run(page: Page) -> None:
    page.get_by_text("Polynomial editor").click()
    page.get_by_label("Coefficients c0, c1, …").fill("40, 2")
    page.get_by_label("Duration (s)").fill("10")
    page.get_by_role("button", name="Preview").click()
    expect(page.get_by_label("Trajectory problems")).to_contain_text("quasi-static")
    page.get_by_label("Coefficients c0, c1, …").fill("40, x")
    page.get_by_role("button", name="Preview").click()
    expect(page.get_by_label("Trajectory problems")).to_contain_text('coefficient c1: "x" is not a number')
    page.get_by_label("Coefficients c0, c1, …").fill("38, 0.05")
    page.get_by_role("button", name="Use this trajectory").click()
    expect(page.locator("#selected")).to_contain_text("polynomial (editor)")


def test_the_3d_view_loads_and_its_wire_bends_during_a_run(page: Page, server: Server) -> None:
    frame = page.frame_locator("#view3d")
    # through the API's own port (proxied), not viser's; framed once the panel knows the session
    expect(page.locator("#view3d")).to_have_attribute("src", server.url + "/view/", timeout=60000)
    expect(frame.locator("body")).to_be_attached(timeout=15000)
    # viser's client in the frame opens its socket through the proxy too
    deadline = time.monotonic() + 120
    while server.http.get("/api/view").json()["clients"] < 1 and time.monotonic() < deadline:
        time.sleep(0.2)
    assert server.http.get("/api/view").json()["clients"] >= 1, "the framed view never connected"
    expect(frame.locator("canvas").first).to_be_attached(timeout=60000)
    traj = server.upload({"kind": "steps", "steps": [{"T_C": 55, "hold_s": 60}]})
    run_id = server.start_run(traj["id"])["id"]
    # Wait on the run's own state, not a wall-clock margin: on a busy machine the simulated
    # heating takes longer in wall time, but the wire must bend before the run ends.
    deadline = time.monotonic() + 600  # a hang guard only
    bent = None
    while bent is None and time.monotonic() < deadline:
        running = server.http.get(f"/api/runs/{run_id}").json()["state"] in ("queued", "running")
        v = server.http.get("/api/view").json()
        if v["wires"] and v["wires"][0]["curvature_model_per_mm"] > 0.02:  # straight is ~0
            bent = v
        elif not running:
            break
        time.sleep(0.2)
    assert bent is not None, "the wire never bent during the run"
    tip = bent["wires"][0]["drawn_tip_mm"]
    assert tip[1] > 1.0  # the drawn tube's tip has left the straight line (y = 0)
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "panel-3d.png"), full_page=True)


def test_offline_banner_and_reconnection(browser: Browser, tmp_path: Path) -> None:
    srv = Server(tmp_path, speed=5.0).start()
    ctx = browser.new_context()
    pg = ctx.new_page()
    try:
        pg.goto(srv.url + "/")
        expect(pg.get_by_text("connected", exact=True)).to_be_visible(timeout=15000)
        pg.get_by_label("Show 3D view").uncheck()
        srv.stop()
        expect(pg.locator("#offline")).to_be_visible(timeout=10000)
        srv2 = Server(tmp_path, speed=5.0, port=srv.port).start()  # back at the same address
        try:
            expect(pg.locator("#offline")).to_be_hidden(timeout=20000)
        finally:
            srv2.stop()
    finally:
        ctx.close()


def test_open_an_old_run_and_replay_it_in_3d(page: Page, server: Server) -> None:
    traj = server.upload({"kind": "steps", "name": "short", "steps": [{"T_C": 40, "hold_s": 20}]})
    run_id = server.start_run(traj["id"])["id"]
    assert server.wait_run(run_id)["state"] == "complete"
    row = page.locator("#runs tr", has=page.get_by_role("cell", name=str(run_id), exact=True))
    expect(row).to_contain_text("complete", timeout=10000)
    # no_wait_after: the framed 3D view (viser, rendering in software here) keeps the page busy,
    # and Playwright's wait for navigations after a click timed out on this loaded machine
    row.get_by_role("button", name="Open").click(no_wait_after=True)
    expect(page.locator("#viewing")).to_contain_text(f"Showing run {run_id}")
    page.wait_for_function("Number(document.querySelector('#chart-temp').dataset.samples) > 9000")
    # On a loaded machine the panel's request can take seconds to leave the page: wait for its
    # answer, then for the view's state (the replay itself lasts 4 s of wall time at 5x)
    with page.expect_response(
        lambda r: r.url.endswith(f"/api/runs/{run_id}/replay"), timeout=60000
    ) as answer:
        row.get_by_role("button", name="Replay 3D").click(no_wait_after=True)
    assert answer.value.status == 202
    deadline = time.monotonic() + 30
    while server.http.get("/api/view").json()["replaying"] != run_id and time.monotonic() < deadline:
        time.sleep(0.05)
    assert server.http.get("/api/view").json()["replaying"] == run_id
    page.get_by_role("button", name="Back to live").click()
    expect(page.locator("#viewing")).to_have_text("")


def test_after_a_reload_the_list_shows_what_is_selected(page: Page, server: Server, tmp_path: Path) -> None:
    """After a reload the list showed #1 while the panel said "Selected trajectory: none" and
    Start was off; choosing the shown option fired nothing (issue 14 §1)."""
    f = tmp_path / "poly.json"
    f.write_text(json.dumps(POLY))
    page.get_by_label("Trajectory file").set_input_files(str(f))
    expect(page.locator("#selected")).to_contain_text("rising polynomial")
    page.reload()
    page.wait_for_function("document.querySelector('#trajectories').options.length > 1")
    expect(page.locator("#trajectories")).to_have_value("")
    expect(page.locator("#trajectories option:checked")).to_have_text("choose a trajectory…")
    expect(page.get_by_role("button", name="Start", exact=True)).to_be_disabled()
    first = page.locator("#trajectories option:not([disabled])").first.get_attribute("value")
    assert first
    page.locator("#trajectories").select_option(first)
    expect(page.locator("#selected")).not_to_contain_text("none")
    expect(page.get_by_role("button", name="Start", exact=True)).to_be_enabled()
