"""The panel's run metadata (issue 15 §1) in Debian's chromium against a real server: the
small form beside Start goes with the run; the runs table edits it after the run, and the
edit reaches the run's file."""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from playwright.sync_api import Browser, Page, expect

from tests.browser.conftest import ROOT, panel_page
from tests.server import Server, wait_file_metadata

pytestmark = pytest.mark.timeout(600)

SHORT = {"kind": "steps", "name": "short", "steps": [{"T_C": 40, "hold_s": 10}]}


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    assert (ROOT / "frontend" / "dist" / "index.html").exists(), "build the panel: ./scripts/setup"
    with Server(tmp_path_factory.mktemp("panel-meta"), speed=5.0) as srv:
        yield srv


@pytest.fixture
def page(browser: Browser, server: Server, request: pytest.FixtureRequest) -> Iterator[Page]:
    with panel_page(browser, server.url, request.node.name, show_3d=False) as pg:
        yield pg


def test_metadata_set_at_start_and_edited_in_the_runs_table(
    page: Page, server: Server, tmp_path: Path
) -> None:
    f = tmp_path / "short.json"
    f.write_text(json.dumps(SHORT))
    page.get_by_label("Trajectory file").set_input_files(str(f))
    expect(page.locator("#selected")).to_contain_text("short")
    page.get_by_label("Sample", exact=True).fill("W3 nitinol")
    page.get_by_label("Operator", exact=True).fill("Ann")
    page.get_by_label("Tags (comma-separated)", exact=True).fill("ramp, first")
    page.get_by_label("Notes", exact=True).fill("from the panel")
    page.get_by_role("button", name="Start", exact=True).click()
    deadline = time.monotonic() + 30
    runs: list[dict] = []  # type: ignore[type-arg]
    while not runs and time.monotonic() < deadline:
        runs = server.http.get("/api/runs").json()["data"]
        time.sleep(0.1)
    assert runs, "the panel started no run"
    rid = runs[-1]["id"]
    assert runs[-1]["metadata"] == {"sample": "W3 nitinol", "operator": "Ann", "notes": "from the panel",
                                    "tags": ["ramp", "first"]}  # fmt: skip
    assert server.wait_run(rid, 240)["state"] == "complete"

    row = page.locator("#runs tr", has=page.get_by_role("cell", name=str(rid), exact=True))
    expect(row).to_contain_text("W3 nitinol · Ann · #ramp · #first", timeout=15000)
    row.get_by_role("button", name=f"Edit run {rid} metadata").click()
    dialog = page.get_by_role("dialog")
    expect(dialog.get_by_label("Run sample")).to_have_value("W3 nitinol")
    dialog.get_by_label("Run sample").fill("")
    dialog.get_by_label("Run operator").fill("Bo")
    dialog.get_by_role("button", name="Save metadata").click()
    expect(row).to_contain_text("Bo · #ramp · #first", timeout=15000)
    meta = server.http.get(f"/api/runs/{rid}").json()["metadata"]
    assert meta == {"operator": "Bo", "notes": "from the panel", "tags": ["ramp", "first"]}
    path = Path(server.storage) / "runs" / f"run-{rid:06d}.h5"
    wait_file_metadata(path, lambda m: m == meta)
