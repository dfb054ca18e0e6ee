"""The panel's Joints section in chromium on `smalab serve --rig rigs/sim-cannula.toml` (issue 11
§5, §6): shown only on a rig with joints; a refused plan says why and when, and Accept offers the
stretched version with its timeline; a joint run's angle plot shows the measured angle reaching
the reference, with the plan's switch and wait markers on the joint plot and the wires' plots,
live and for the stored run opened again; a finished joint run's figures, and the warnings of one
whose joint did not follow, in words."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from playwright.sync_api import Browser, Page, expect

from tests.browser.conftest import ARTIFACTS, ROOT, panel_page
from tests.server import Server

pytestmark = pytest.mark.timeout(600)  # a real server and chromium; the machine may be busy
RIG = ROOT / "rigs" / "sim-cannula.toml"
WAIT_S = 600.0  # a busy 2-core machine: the sim clock slows rather than the test failing
# 15° then -5° after 15 s: sooner than wire 0 can cool below M_f (refused; stretched, it runs).
REVERSAL = {"kind": "steps", "variable": "angle_deg", "joint": 0,
            "steps": [{"angle_deg": 15, "hold_s": 15}, {"angle_deg": -5, "hold_s": 15}]}  # fmt: skip


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    assert (ROOT / "frontend" / "dist" / "index.html").exists(), "build the panel: ./scripts/setup"
    with Server(tmp_path_factory.mktemp("joints"), speed=20.0, args=("--rig", str(RIG))) as srv:
        yield srv


@pytest.fixture
def page(browser: Browser, server: Server, request: pytest.FixtureRequest) -> Iterator[Page]:
    with panel_page(browser, server.url, request.node.name, show_3d=False) as pg:
        yield pg
    for run in server.http.get("/api/queue").json()["data"]:
        server.http.delete(f"/api/queue/{run['id']}")


def _joint_plot(page: Page, k: int) -> dict[str, Any]:
    out: dict[str, Any] = page.evaluate(f"window.__smalab.joint({k})")
    return out


def _type_reversal(page: Page) -> None:
    page.select_option("#joint-input", "angles")
    page.fill("#joint-spec", json.dumps(REVERSAL))


def test_the_section_shows_only_on_a_rig_with_joints(page: Page, browser: Browser, tmp_path: Path) -> None:
    expect(page.locator("#joints")).to_be_visible(timeout=15000)
    expect(page.locator("#joint-charts .chart")).to_have_count(2)
    assert _joint_plot(page, 0)["labels"][:2] == ["reference (deg)", "measured (deg)"]
    with Server(tmp_path, speed=5.0) as plain, panel_page(browser, plain.url, "plain", show_3d=False) as pg:
        expect(pg.locator("#controls")).to_be_visible()
        pg.wait_for_function("document.getElementById('rig').textContent !== 'rig: —'", timeout=15000)
        expect(pg.locator("#joints")).to_be_hidden()


def test_a_refused_plan_says_why_and_accept_offers_the_stretched_one(page: Page) -> None:
    _type_reversal(page)
    page.click("#joint-preview")
    refusal = page.locator("#joint-refusal")
    expect(refusal).to_contain_text("Refused at t = 15.0 s", timeout=30000)
    expect(refusal).to_contain_text("cooling")
    expect(refusal).to_contain_text("The nearest feasible version takes")
    expect(page.locator("#joint-plan")).to_be_hidden()
    page.click("#joint-accept")
    expect(page.locator("#joint-summary")).to_contain_text("the stretched version, accepted", timeout=30000)
    expect(refusal).to_be_hidden()
    # wire 0 heats first, wire 1 after the wait; the waits are drawn and listed with reasons
    expect(page.locator('.joint-tl-bar[data-wire="0"] .joint-heat').first).to_be_attached()
    expect(page.locator('.joint-tl-bar[data-wire="1"] .joint-heat').first).to_be_attached()
    expect(page.locator('.joint-tl-bar[data-wire="0"] .joint-wait').first).to_be_attached()
    # wire 0's cooling wait on wire 0's row; wire 1's preheat on its own (issue 11 review)
    expect(page.locator('.joint-tl-bar[data-wire="0"] .joint-wait[title*="wire 0 cooling"]')).to_have_count(1)
    expect(page.locator('.joint-tl-bar[data-wire="1"] .joint-wait[title*="cooling"]')).to_have_count(0)
    expect(page.locator(".joint-tl-axis .joint-tl-tick").first).to_have_text("0")
    details = page.locator("#joint-details")
    expect(details).to_contain_text("switch to wire 1 at")
    expect(details).to_contain_text("1 switch(es), the fewest 1")
    expect(page.locator("#errors")).to_be_hidden()


def test_a_tip_path_out_of_reach_is_refused_naming_the_waypoint(page: Page) -> None:
    page.select_option("#joint-input", "tip")
    page.fill("#joint-spec", json.dumps({"waypoints_mm": [[92, 0], [60, 60]], "t_s": [0, 10]}))
    page.click("#joint-preview")
    refusal = page.locator("#joint-refusal")
    expect(refusal).to_contain_text("Refused at t = 10.0 s", timeout=30000)
    expect(refusal).to_contain_text("waypoint 1")
    expect(page.locator("#joint-accept")).to_have_count(0)  # nothing nearer to offer


def test_a_joint_run_draws_angles_reaching_the_reference_with_markers(page: Page, server: Server) -> None:
    _type_reversal(page)
    page.click("#joint-preview")
    page.click("#joint-accept")
    expect(page.locator("#joint-summary")).to_contain_text("accepted", timeout=30000)
    expect(page.locator("#joint-controller")).to_have_value("model")  # the docs' controller for joints
    page.click("#joint-start")
    expect(page.locator("#joint-message")).to_contain_text("Joint run", timeout=30000)
    rid = int(page.locator("#joint-message").inner_text().split()[2])
    done = server.wait_run(rid, WAIT_S)
    assert done["state"] == "complete", done["reason"]

    def reached(p: dict[str, Any]) -> bool:
        ref = [v for v in p["data"][1] if v is not None]
        meas = [v for v in p["data"][2] if v is not None]
        return bool(ref and meas) and ref[-1] == -5.0 and meas[-1] < -3.0  # reversed, on the reference's side

    page.wait_for_function(
        "(() => { const p = window.__smalab.joint(0); const r = (p.data[1] ?? []).filter(v => v !== null);"
        " const m = (p.data[2] ?? []).filter(v => v !== null); return r.length > 0 && m.length > 0"
        " && r[r.length-1] === -5 && m[m.length-1] < -3; })()",
        timeout=60000,
    )
    live = _joint_plot(page, 0)
    assert reached(live)
    assert max(v for v in live["data"][2] if v is not None) > 12.0  # it went to 15° first
    assert any(v is not None for v in live["data"][3])  # the moment estimate
    for chart in ("#chart-joint-0", "#chart-temp"):  # the plan's markers on every linked plot
        expect(page.locator(f"{chart} .plot-marker.marker-switch")).to_have_count(1, timeout=30000)
        expect(page.locator(f"{chart} .plot-marker.marker-wait").first).to_be_attached()
    title = page.locator("#chart-joint-0 .plot-marker.marker-switch").get_attribute("title") or ""
    assert "switch to wire 1" in title

    # the message follows the run's state: not "running" once it has ended
    expect(page.locator("#joint-message")).to_have_text(f"Joint run {rid} complete.", timeout=30000)
    csv_reads: list[str] = []
    page.on("request", lambda r: csv_reads.append(r.url) if r.url.endswith(f"/runs/{rid}/data.csv") else None)
    page.get_by_role("button", name=f"Open run {rid}").click()
    expect(page.locator("#viewing")).to_contain_text(f"Showing run {rid}", timeout=30000)
    page.wait_for_function(
        "(() => { const p = window.__smalab.joint(0); const m = (p.data[2] ?? []).filter(v => v !== null);"
        " return m.length > 10 && m[m.length-1] < -3; })()",
        timeout=30000,
    )
    stored = _joint_plot(page, 0)
    assert reached(stored)
    assert len(csv_reads) == 1, csv_reads  # the joint plots parse the data the plots opened
    expect(page.locator("#chart-joint-0 .plot-marker.marker-switch")).to_have_count(1, timeout=30000)
    # its figures: a step's RMS angle error over the run is large (the joint takes seconds to
    # reach each step, as its plan does), so the one where the plan is at the reference is said
    # beside it, and the warning judges that one: none here (the panel's joint run has the model
    # controller's integral off, docs/joints.md)
    expect(page.locator("#joint-figures")).to_have_attribute("data-run", str(rid), timeout=30000)
    expect(page.locator("#joint-figures-list")).to_contain_text("joint 0 (")
    expect(page.locator("#joint-figures-list")).to_contain_text("1 switch (the plan's 1)")
    expect(page.locator("#joint-figures-list")).to_contain_text("where the plan is at the reference")
    expect(page.locator("#joint-warnings li.warning")).to_have_count(0)


def test_a_joint_run_that_does_not_follow_shows_its_warnings(page: Page, server: Server) -> None:
    # the paper's Eq. 9 widths are too short on this rig to move the joint (docs/joints.md)
    ramp = {"kind": "table", "variable": "angle_deg", "joint": 0, "t_s": [0, 20, 40], "values": [0, 10, 10]}
    page.select_option("#joint-input", "angles")
    page.fill("#joint-spec", json.dumps(ramp))
    page.select_option("#joint-controller", "paper")
    page.click("#joint-start")
    expect(page.locator("#joint-message")).to_contain_text("Joint run", timeout=30000)
    rid = int(page.locator("#joint-message").inner_text().split()[2])
    done = server.wait_run(rid, WAIT_S)
    assert done["state"] == "complete", done["reason"]
    figures = page.locator("#joint-figures")
    expect(figures).to_have_attribute("data-run", str(rid), timeout=30000)
    expect(page.locator("#joint-figures-title")).to_have_text(f"Joint run {rid}'s figures (complete)")
    warning = page.locator("#joint-warnings li.warning").filter(has_text="is over 2°")
    expect(warning).to_be_visible()
    expect(warning).to_contain_text("Warning: joint 0 (")
    expect(warning).to_contain_text("the joint did not follow its reference")
    # styled as a warning: the amber of either theme, unlike the figures' plain lines
    colour = warning.evaluate("e => getComputedStyle(e).backgroundColor")
    plain = page.locator("#joint-figures-list li").first.evaluate("e => getComputedStyle(e).backgroundColor")
    assert colour in ("rgb(255, 246, 221)", "rgb(58, 50, 16)") and colour != plain, (colour, plain)
    expect(page.locator("#joint-figures-list")).to_contain_text("RMS angle error")
    ARTIFACTS.mkdir(exist_ok=True)
    page.locator("#joints").screenshot(path=str(ARTIFACTS / "joint-run-warnings.png"))
