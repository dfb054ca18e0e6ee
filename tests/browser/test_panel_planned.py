"""The `planned` controller picked in the panel (issue 12): the run says it is planning the
heating, in words with about how long, then runs; its record names the controller."""

from __future__ import annotations

import json
import re
from pathlib import Path

from playwright.sync_api import Page, expect

from tests.browser import panel_fixtures as fixtures
from tests.server import Server

server, page = fixtures.server, fixtures.page  # the module's server and page

# 60 s: its plan takes several seconds of CPU, so the planning phase is there to be seen.
RAMP = {"kind": "polynomial", "name": "planned ramp", "coefficients": [30.0, 0.25], "duration_s": 60.0}


def test_picking_planned_shows_the_planning_phase_then_the_run(
    page: Page, server: Server, tmp_path: Path
) -> None:
    f = tmp_path / "ramp.json"
    f.write_text(json.dumps(RAMP))
    page.get_by_label("Trajectory file").set_input_files(str(f))
    expect(page.locator("#selected")).to_contain_text("planned ramp")
    page.locator("#controller").select_option("planned")
    page.get_by_role("button", name="Start", exact=True).click()
    progress = page.locator("#progress")
    expect(progress).to_have_text(
        re.compile(r"Run \d+: Planning the heating: (about \d+ (s|min)|.* so far, longer than the)"),
        timeout=30000,
    )
    rid = server.http.get("/api/health").json()["run_id"]
    assert server.http.get(f"/api/runs/{rid}").json()["state"] in ("planning", "running")
    expect(progress).to_contain_text(f"Run {rid} is running", timeout=180000)
    expect(page.locator("#run-wires")).to_contain_text("planned", timeout=30000)
    server.http.post(f"/api/runs/{rid}/stop")
    expect(progress).to_have_text("No run.", timeout=30000)
    run = server.http.get(f"/api/runs/{rid}").json()
    assert run["controller"] == "planned" and run["plan"]["phase"] == "made"
    # The runs table: found by the "planned" controller filter, the controller in its own column.
    page.get_by_label("Run controller").select_option("planned")
    rows = page.locator("#runs tr")
    expect(rows).to_have_count(1, timeout=10000)
    expect(rows.first).to_have_attribute("data-run", str(rid))
    expect(rows.first.locator("td").nth(2)).to_have_text(re.compile(r"^planned ramp \(#\d+\)$"))
    expect(rows.first.locator("td").nth(4)).to_have_text("planned")
