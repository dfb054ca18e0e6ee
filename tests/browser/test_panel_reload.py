"""A reload mid-run (issue 14, the new-researcher review): the tab keeps its operator lease
(sessionStorage), so the operator is not locked out of their own run."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest
from playwright.sync_api import Page, expect

from tests.browser import panel_fixtures as fixtures
from tests.browser.conftest import ROOT
from tests.server import Server

page = fixtures.page  # the module's page


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    """A lease far longer than the test: a busy machine must not let it lapse mid-test."""
    assert (ROOT / "frontend" / "dist" / "index.html").exists(), "build the panel: ./scripts/setup"
    with Server(tmp_path_factory.mktemp("reload"), speed=5.0, SMALAB_LEASE_S="300") as srv:
        yield srv


LONG = {"kind": "steps", "name": "long hold", "steps": [{"T_C": 40, "hold_s": 600}]}


def start_long_run(page: Page, tmp_path: Path) -> None:
    f = tmp_path / "long.json"
    f.write_text(json.dumps(LONG))
    page.get_by_label("Trajectory file").set_input_files(str(f))
    expect(page.locator("#selected")).to_contain_text("long hold")
    page.get_by_role("button", name="Start", exact=True).click()
    expect(page.locator("#progress")).to_contain_text("running", timeout=30000)


def test_a_reload_mid_run_keeps_the_operators_control(page: Page, server: Server, tmp_path: Path) -> None:
    page.get_by_label("Your name").fill("Alice")
    page.get_by_role("button", name="Take control").click()
    expect(page.locator("#control")).to_have_text("control: Alice (you)", timeout=30000)
    start_long_run(page, tmp_path)
    rid = server.http.get("/api/health").json()["run_id"]
    assert rid is not None
    page.reload()
    expect(page.get_by_text("connected", exact=True)).to_be_visible(timeout=30000)
    expect(page.locator("#control")).to_have_text("control: Alice (you)", timeout=30000)
    expect(page.locator("#lease-reason")).to_be_hidden()
    expect(page.get_by_role("button", name="Release control")).to_be_enabled()
    expect(page.locator("#operate-run")).not_to_have_attribute("disabled", "")  # Start needs a selection too
    for name in ("Stop", "Reset"):
        expect(page.get_by_role("button", name=name, exact=True)).to_be_enabled()
    # the kept lease works: the run is stopped from the reloaded page, the lease still Alice's
    page.get_by_role("button", name="Stop", exact=True).click()
    assert server.wait_run(rid)["state"] == "stopped"
    expect(page.locator("#errors")).to_be_hidden()
    assert server.http.get("/api/health").json()["lease"]["holder"] == "Alice"
    page.get_by_role("button", name="Release control").click()
    expect(page.locator("#control")).to_have_text("control: free", timeout=30000)


STEP = {
    "kind": "steps",
    "name": "step at 10 s",
    "steps": [{"T_C": 40, "hold_s": 10}, {"T_C": 45, "hold_s": 600}],
}

# The reference on the temperature plot at run time < 8 s and 12-14 s (null: no such row).
REFERENCE_AT = """() => {
  const p = window.__smalab.plot('temp');
  const x = p.data[0] ?? [];
  const r = p.data[1 + p.labels.findIndex((l) => l.includes('reference'))] ?? []; // data[0]: time
  let early = null, late = null;
  for (let i = 0; i < x.length; i++) {
    if (r[i] == null) continue;
    if (x[i] < 8) early = r[i];
    if (x[i] > 12 && x[i] < 14) late = r[i];
  }
  return [early, late];
}"""


def test_a_reload_mid_run_plots_on_the_runs_time_with_its_earlier_markers(page: Page, server: Server) -> None:
    traj = server.upload(STEP)
    rid = server.start_run(traj["id"])["id"]
    page.wait_for_function("(window.__smalab.plot('temp').data[0] ?? []).at(-1) > 15", timeout=60000)
    r = server.http.patch("/api/gains", json={"paper": {"kt": 701}})  # an event before the reload
    assert r.status_code == 200
    expect(page.locator("#chart-temp .plot-marker.marker-gains").first).to_be_attached(timeout=30000)
    page.reload()
    expect(page.get_by_text("connected", exact=True)).to_be_visible(timeout=30000)
    page.locator('input[name="window"][value="all"]').check()
    # the axis is the run's time: the 10 s set-point step sits at 10 s (40 °C before, 45 °C after),
    # the rows from before the reload drawn too (the run's data so far)
    page.wait_for_function(
        f"(() => {{ const [a, b] = ({REFERENCE_AT})(); return a === 40 && b === 45; }})()", timeout=60000
    )
    # the gain change from before the reload is a marker again (from the run's events)
    expect(page.locator("#chart-temp .plot-marker.marker-gains").first).to_be_attached(timeout=30000)
    assert server.http.get("/api/health").json()["run_id"] == rid
    server.http.patch("/api/gains", json={"paper": {"kt": 700}})


def test_the_run_just_ended_stays_on_the_plots_to_note(page: Page, server: Server) -> None:
    traj = server.upload({"kind": "steps", "name": "short", "steps": [{"T_C": 40, "hold_s": 10}]})
    rid = server.start_run(traj["id"])["id"]
    page.wait_for_function(f"window.__smalab.liveRun() === {rid}", timeout=60000)
    assert server.wait_run(rid)["state"] == "complete"
    expect(page.locator("#viewing")).to_contain_text(f"Showing run {rid}", timeout=30000)
    page.wait_for_timeout(3000)  # the live rows after the end do not take the plots back
    expect(page.locator("#viewing")).to_contain_text(f"Showing run {rid}")
    page.locator("#note-text").fill("after the end")
    page.get_by_role("button", name="Add note").click()
    expect(page.locator("#note-said")).to_contain_text(f"Note added to run {rid}", timeout=30000)
    kinds = [e["kind"] for e in server.http.get(f"/api/runs/{rid}/events").json()["data"]]
    assert "note" in kinds
    page.get_by_role("button", name="Back to live").click()
    expect(page.locator("#viewing")).not_to_contain_text("Showing run")


def test_after_an_emergency_stop_the_run_card_says_tripped(page: Page, server: Server) -> None:
    traj = server.upload(LONG)
    rid = server.start_run(traj["id"])["id"]
    expect(page.locator("#run-state")).to_have_text(f"Run {rid}: running.", timeout=30000)
    page.get_by_role("button", name="Emergency stop").click()
    expect(page.locator("#safety")).to_have_text("safety: TRIPPED", timeout=30000)
    expect(page.locator("#progress")).to_have_text("No run.", timeout=30000)
    # never "running" beside the trip once the rig says no run goes
    assert page.locator("#run-state").inner_text() != f"Run {rid}: running."
    expect(page.locator("#run-state")).to_contain_text(f"Run {rid} tripped", timeout=30000)
    page.get_by_role("button", name="Reset", exact=True).click()
    expect(page.locator("#safety")).to_have_text("safety: armed", timeout=30000)
