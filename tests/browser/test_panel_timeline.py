"""One timeline for a stored run (issue 14 §3): Play / Pause, a scrub bar and a speed that set
the plots' shared cursor (the store's cursorS) and move the 3D view's replay to the same run
time, read back through GET /api/view; Back to live ends the replay."""

from __future__ import annotations

from playwright.sync_api import Page, expect

from tests.browser import panel_fixtures as fixtures
from tests.server import Server

server, page = fixtures.server, fixtures.page  # the module's server and page


def test_scrubbing_and_playing_the_timeline_moves_the_3d_view(page: Page, server: Server) -> None:
    traj = server.upload(
        {
            "kind": "steps",
            "name": "two steps",
            "steps": [{"T_C": 45, "hold_s": 10}, {"T_C": 55, "hold_s": 10}],
        }
    )
    rid = server.start_run(traj["id"])["id"]
    assert server.wait_run(rid)["state"] == "complete"
    timeline = page.get_by_role("group", name=f"Run {rid} timeline")
    expect(timeline).to_be_visible(timeout=30000)  # the run just ended stays on the plots, as if opened
    readout = page.locator("#tl-time")
    # Opening it again remakes the timeline once its data is read: a scrub before that is undone
    # (seen on a loaded machine). Only the opened run's timeline rewrites this text.
    page.evaluate("document.getElementById('tl-time').textContent = 'before the open'")
    page.get_by_role("button", name=f"Open run {rid}", exact=True).click(timeout=30000)
    expect(timeline).to_be_visible(timeout=30000)
    expect(readout).to_have_text("t = 0.0 of 20.0 s", timeout=30000)
    # Scrub to 12.5 s: the cursor is there and the 3D view shows that time, paused
    page.get_by_role("slider", name="Run time (s)").fill("12.5")
    expect(readout).to_have_text("t = 12.5 of 20.0 s")
    expect(page.locator("#timeline")).to_have_attribute("data-cursor-s", "12.5")
    v = server.view_when(lambda v: v["replay"] is not None and abs(v["replay"]["t_s"] - 12.5) < 0.01)
    assert v["replaying"] == rid and v["replay"]["paused"] is True
    hot = v["wires"][0]["T_C"]
    page.get_by_role("slider", name="Run time (s)").fill("4")
    v = server.view_when(lambda v: abs(v["replay"]["t_s"] - 4.0) < 0.01)
    assert v["wires"][0]["T_C"] < hot  # the first step is the cooler one
    # Play at 50x: the cursor and the 3D view run to the end and hold there
    page.get_by_label("Speed").select_option("50")
    page.get_by_role("button", name="Play", exact=True).click()
    expect(page.get_by_role("button", name="Pause", exact=True)).to_be_visible()
    v = server.view_when(lambda v: v["replay"]["speed"] == 50 and v["replay"]["t_s"] > 4.5)
    expect(readout).to_have_text("t = 20.0 of 20.0 s", timeout=30000)
    expect(page.get_by_role("button", name="Play", exact=True)).to_be_visible()
    v = server.view_when(
        lambda v: v["replay"]["t_s"] >= v["replay"]["end_s"] - 0.01 and v["replay"]["paused"]
    )
    cursor = float(page.locator("#timeline").get_attribute("data-cursor-s") or 0)
    assert abs(cursor - v["replay"]["end_s"]) < 0.01  # the run's last tick (19.998 s)
    # Back to live: the timeline goes, the cursor is cleared, the 3D view shows live telemetry
    page.get_by_role("button", name="Back to live").click()
    expect(timeline).to_be_hidden()
    expect(page.locator("#timeline")).to_have_attribute("data-cursor-s", "")
    server.view_when(lambda v: v["replaying"] is None and v["replay"] is None)
