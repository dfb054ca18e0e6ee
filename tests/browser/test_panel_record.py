"""The run record lists every gain change made during the run, with its run time (issue 14 §1),
read from the run's own events: it is still there after a reload."""

from __future__ import annotations

from playwright.sync_api import Page, expect

from tests.browser import panel_fixtures as fixtures
from tests.server import Server

server, page = fixtures.server, fixtures.page  # the module's server and page


def test_the_run_record_lists_each_gain_change_with_its_time(page: Page, server: Server) -> None:
    traj = server.upload({"kind": "steps", "name": "hold", "steps": [{"T_C": 42, "hold_s": 300}]})
    run = server.start_run(traj["id"])
    expect(page.locator("#progress")).to_contain_text(f"Run {run['id']} is running", timeout=30000)
    kp = page.get_by_label("Kp", exact=True)
    for value in ("60", "65"):
        kp.fill(value)
        kp.press("Enter")
        expect(kp).to_have_value(value)
        page.wait_for_timeout(1500)  # apart in run time
    changes = page.get_by_role("list", name="Gain changes in the run").get_by_role("listitem")
    expect(changes).to_have_count(2, timeout=30000)
    expect(changes.nth(0)).to_contain_text("Kp 60 (was 55)")
    expect(changes.nth(1)).to_contain_text("Kp 65 (was 60)")
    t0 = float(changes.nth(0).inner_text().split("t = ")[1].split(" s")[0])
    t1 = float(changes.nth(1).inner_text().split("t = ")[1].split(" s")[0])
    assert 0 <= t0 < t1
    server.http.post(f"/api/runs/{run['id']}/stop")
    assert server.wait_run(run["id"])["state"] == "stopped"
    page.reload()
    expect(page.get_by_text("connected", exact=True)).to_be_visible(timeout=15000)
    expect(page.locator("#run-wires")).to_have_attribute("data-run", str(run["id"]), timeout=30000)
    expect(changes).to_have_count(2, timeout=30000)
    expect(changes.nth(1)).to_contain_text(f"t = {t1:.1f} s")
    server.http.patch("/api/gains", json={"paper": {"kp": 55}})
    # A later run, then the first one opened from the runs table: the record is the opened run's.
    later = server.start_run(traj["id"])
    expect(page.locator("#run-wires")).to_have_attribute("data-run", str(later["id"]), timeout=30000)
    server.http.post(f"/api/runs/{later['id']}/stop")
    assert server.wait_run(later["id"])["state"] == "stopped"
    page.get_by_role("button", name=f"Open run {run['id']}", exact=True).click()
    expect(page.locator("#run-wires")).to_have_attribute("data-run", str(run["id"]), timeout=30000)
    expect(changes).to_have_count(2, timeout=30000)
