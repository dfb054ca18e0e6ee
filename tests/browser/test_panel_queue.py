"""Start during a run queues (issue 14 §1): the panel says so ("queued behind run N"), shows
the queue (what runs next, each with a button to take it off), and a Stop by hand asks before
the queued run starts heating."""

from __future__ import annotations

import json
from pathlib import Path

from playwright.sync_api import Page, expect

from tests.browser import panel_fixtures as fixtures
from tests.server import Server

server, page = fixtures.server, fixtures.page  # the module's server and page

LONG = {"kind": "steps", "name": "long hold", "steps": [{"T_C": 40, "hold_s": 600}]}


def select_long(page: Page, tmp_path: Path) -> None:
    f = tmp_path / "long.json"
    f.write_text(json.dumps(LONG))
    page.get_by_label("Trajectory file").set_input_files(str(f))
    expect(page.locator("#selected")).to_contain_text("long hold")


def queued_ids(server: Server) -> list[int]:
    return [r["id"] for r in server.http.get("/api/queue").json()["data"]]


def test_start_during_a_run_says_queued_and_shows_the_queue(
    page: Page, server: Server, tmp_path: Path
) -> None:
    select_long(page, tmp_path)
    start = page.get_by_role("button", name="Start", exact=True)
    start.click()
    expect(page.locator("#progress")).to_contain_text("is running", timeout=30000)
    running = server.http.get("/api/health").json()["run_id"]
    start.click()
    expect(page.locator("#run-message")).to_contain_text(f"queued behind run {running}", timeout=30000)
    (second,) = queued_ids(server)
    start.click()
    expect(page.locator("#run-message")).to_contain_text(f"queued behind run {second}", timeout=30000)
    second_, third = queued_ids(server)
    queue = page.get_by_role("list", name="Queue")
    expect(queue.get_by_role("listitem")).to_have_count(2, timeout=30000)
    expect(queue.get_by_role("listitem").first).to_contain_text(f"run {second}")
    expect(queue.get_by_role("listitem").first).to_contain_text("next")
    queue.get_by_role("button", name=f"Remove run {second} from the queue").click()
    expect(queue.get_by_role("listitem")).to_have_count(1, timeout=30000)
    assert queued_ids(server) == [third]
    assert server.http.get(f"/api/runs/{second}").json()["reason"] == "removed from the queue"
    assert server.http.get("/api/health").json()["run_id"] == running  # the running one untouched


def test_a_stop_by_hand_asks_before_the_queued_run_starts(page: Page, server: Server, tmp_path: Path) -> None:
    select_long(page, tmp_path)
    start = page.get_by_role("button", name="Start", exact=True)
    start.click()
    expect(page.locator("#progress")).to_contain_text("is running", timeout=30000)
    first = server.http.get("/api/health").json()["run_id"]
    start.click()
    expect(page.locator("#run-message")).to_contain_text("queued behind", timeout=30000)
    (queued,) = queued_ids(server)

    page.get_by_role("button", name="Stop", exact=True).click()
    ask = page.get_by_role("dialog", name="Start the queued run?")
    expect(ask).to_be_visible()
    expect(ask).to_contain_text(f"run {queued}")
    assert server.http.get("/api/health").json()["run_id"] == first  # nothing done before the answer
    ask.get_by_role("button", name="Stop and clear the queue").click()
    expect(page.locator("#progress")).to_have_text("No run.", timeout=30000)
    assert server.wait_run(first)["state"] == "stopped"
    assert server.http.get(f"/api/runs/{queued}").json()["state"] == "stopped"
    assert queued_ids(server) == []
    # The record is the run that was stopped, not the one taken out of the queue (which never
    # ran), and the message no longer says a run is queued.
    expect(page.locator("#run-wires")).to_have_attribute("data-run", str(first), timeout=30000)
    expect(page.locator("#run-message")).not_to_contain_text("queued behind", timeout=30000)

    # The other answer: the queued one runs next.
    start.click()
    expect(page.locator("#progress")).to_contain_text("is running", timeout=30000)
    now = server.http.get("/api/health").json()["run_id"]
    start.click()
    expect(page.locator("#run-message")).to_contain_text(f"queued behind run {now}", timeout=30000)
    (after,) = queued_ids(server)
    page.get_by_role("button", name="Stop", exact=True).click()
    page.get_by_role("dialog", name="Start the queued run?").get_by_role(
        "button", name=f"Stop and start run {after}"
    ).click()
    expect(page.locator("#progress")).to_contain_text(f"Run {after} is running", timeout=60000)
    assert server.wait_run(now)["state"] == "stopped"
