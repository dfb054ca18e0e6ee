"""The runs table (issue 14 §3): date, trajectory, duration, controller, state and figures per
run; search and filters (text, state, controller); "Open run N" scrolls to the plots; and the
run card says "tripped" as the table does."""

from __future__ import annotations

import re

from playwright.sync_api import Page, expect

from tests.browser import panel_fixtures as fixtures
from tests.server import Server

server, page = fixtures.server, fixtures.page  # the module's server and page


def test_the_runs_table_is_searched_filtered_and_opens_at_the_plots(page: Page, server: Server) -> None:
    alpha = server.upload({"kind": "steps", "name": "alpha steps", "steps": [{"T_C": 40, "hold_s": 10}]})
    beta = server.upload({"kind": "steps", "name": "beta hold", "steps": [{"T_C": 42, "hold_s": 600}]})
    done = server.start_run(alpha["id"])["id"]
    assert server.wait_run(done)["state"] == "complete"
    stopped = server.start_run(beta["id"], controller="model")["id"]
    server.wait_for(lambda h: h["run_id"] == stopped, 30)
    server.http.post(f"/api/runs/{stopped}/stop")
    assert server.wait_run(stopped)["state"] == "stopped"
    tripped = server.start_run(beta["id"])["id"]
    server.wait_for(lambda h: h["run_id"] == tripped, 30)
    server.http.post("/api/estop")
    assert server.wait_run(tripped)["state"] == "tripped"

    # The run card says it too, not only the table.
    card = page.locator("#run-state")
    expect(card).to_contain_text(f"Run {tripped} tripped", timeout=30000)
    expect(card).to_have_attribute("data-state", "tripped")
    server.http.post("/api/reset")

    rows = page.locator("#runs tr")
    row = page.locator(f"#runs tr[data-run='{stopped}']")
    expect(row).to_contain_text("beta hold", timeout=30000)
    cells = row.locator("td")
    expect(cells.nth(1)).to_have_text(re.compile(r"^\d{4}-\d\d-\d\d \d\d:\d\d$"))  # the date
    expect(cells.nth(3)).to_have_text(re.compile(r"^\d+ of 600 s$"))  # how far it got
    expect(cells.nth(2)).to_have_text(f"beta hold (#{beta['id']})")  # the controller has its own column
    expect(page.locator("#history thead th").nth(2)).to_have_text("trajectory")
    expect(cells.nth(4)).to_have_text("model")
    expect(cells.nth(5)).to_have_text("stopped")
    expect(page.locator(f"#runs tr[data-run='{done}'] td").nth(3)).to_have_text("10 s")

    # Every state and controller is a choice (planning, planned too).
    states = page.get_by_label("Run state").locator("option")
    expect(states).to_have_text(
        ["any state", "queued", "planning", "running", "complete", "stopped", "tripped", "incomplete"]
    )
    controllers = page.get_by_label("Run controller").locator("option")
    expect(controllers).to_have_text(
        ["any controller", "paper", "model", "planned (a heating plan made first)", "open loop (calibration)"]
    )

    search = page.get_by_label("Search runs")
    search.fill("beta")
    expect(rows).to_have_count(2)
    expect(page.locator("#runs-count")).to_have_text("Showing 2 of 3 runs")
    page.get_by_label("Run state").select_option("tripped")
    expect(rows).to_have_count(1)
    expect(rows.first).to_have_attribute("data-run", str(tripped))
    page.get_by_label("Run state").select_option("")
    page.get_by_label("Run controller").select_option("model")
    expect(rows).to_have_count(1)
    expect(rows.first).to_have_attribute("data-run", str(stopped))
    search.fill("no such run")
    expect(rows).to_have_count(0)
    search.fill("")
    page.get_by_label("Run controller").select_option("")
    expect(rows).to_have_count(3)

    # Open: the run shows in the plots, scrolled to
    page.locator("#history").scroll_into_view_if_needed()
    expect(page.locator("#chart-temp")).not_to_be_in_viewport()
    page.get_by_role("button", name=f"Open run {done}", exact=True).click()
    expect(page.locator("#viewing")).to_contain_text(f"Showing run {done}", timeout=30000)
    expect(page.locator("#chart-temp")).to_be_in_viewport()
