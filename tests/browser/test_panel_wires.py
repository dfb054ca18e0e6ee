"""The panel shows each wire of a run (issue 10 §4): a two-wire run with its own
trajectory and controller per wire, started through the API of a real `smalab serve
--wires 2`, drawn in Debian's chromium with each wire's series (read back through the
panel's test handle, `window.__smalab.plot`), and each wire's program and figures in
the run record and the runs table once it has ended."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest
from playwright.sync_api import Browser, Page, expect

from tests.browser.conftest import ROOT, panel_page
from tests.server import Server

# Wire 0 holds 28 °C; wire 1 ramps 30 -> 36 °C: their references differ all along,
# and each wire reaches its first value within the run (else it has no RMS figure).
STEPS = {"kind": "steps", "name": "hold 28", "steps": [{"T_C": 28, "hold_s": 24}]}
RAMP = {"kind": "table", "name": "ramp to 36", "t_s": [0, 8, 24], "values": [30, 30, 36]}


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    assert (ROOT / "frontend" / "dist" / "index.html").exists(), "build the panel: ./scripts/setup"
    with Server(tmp_path_factory.mktemp("panel-wires"), speed=5.0, args=("--wires", "2")) as srv:
        yield srv


@pytest.fixture
def page(browser: Browser, server: Server, request: pytest.FixtureRequest) -> Iterator[Page]:
    with panel_page(browser, server.url, request.node.name, show_3d=False) as pg:
        yield pg


def plot(page: Page, which: str) -> dict[str, Any]:
    got: dict[str, Any] = page.evaluate("(w) => window.__smalab.plot(w)", which)
    return got


def series(p: dict[str, Any], label: str) -> list[float]:
    """The non-null values of the series with this label (data[0] is time)."""
    i = p["labels"].index(label)
    return [v for v in p["data"][i + 1] if v is not None]


def precision3(x: float) -> str:
    """As the panel shows a figure: JavaScript's toPrecision(3) (0.100, 0.0712, 1.23)."""
    return f"{x:#.3g}"


def test_a_two_wire_run_shows_each_wire_and_its_figures(page: Page, server: Server) -> None:
    a, b = server.upload(STEPS), server.upload(RAMP)
    body = {"wires": [{"wire": 0, "trajectory_id": a["id"], "controller": "paper"},
                      {"wire": 1, "trajectory_id": b["id"], "controller": "model"}], "seed": 2}  # fmt: skip
    r = server.http.post("/api/runs", json=body)
    assert r.status_code == 201, r.text
    rid = r.json()["id"]

    expect(page.locator("#progress")).to_contain_text(f"Run {rid} is running", timeout=20000)
    expect(page.locator("#chart-temp")).to_have_attribute("data-wires", "2")
    temp = plot(page, "temp")
    assert temp["labels"] == [
        "wire 0 reference (°C)",
        "wire 0 measured (°C)",
        "wire 1 reference (°C)",
        "wire 1 measured (°C)",
    ]
    assert plot(page, "width")["labels"] == ["wire 0 width (ms)", "wire 1 width (ms)"]
    assert plot(page, "strain")["labels"] == [
        "wire 0 model",
        "wire 0 encoder",
        "wire 1 model",
        "wire 1 encoder",
    ]
    # The record names each wire's trajectory and controller while it runs.
    record = page.get_by_label("The run, per wire")
    expect(record).to_have_attribute("data-run", str(rid), timeout=10000)
    expect(record.locator("li").nth(0)).to_contain_text(f"wire 0: hold 28 (#{a['id']}), paper")
    expect(record.locator("li").nth(1)).to_contain_text(f"wire 1: ramp to 36 (#{b['id']}), model")

    done = server.wait_run(rid, 180.0)
    assert done["state"] == "complete", done["reason"]
    # Every sample of the run drawn: wait for the plots to reach the run's end (24 s).
    page.wait_for_function(
        "() => { const t = window.__smalab.plot('temp').data[0]; return t[t.length - 1] > 23.5; }",
        timeout=20000,
    )
    temp = plot(page, "temp")
    ref0, ref1 = series(temp, "wire 0 reference (°C)"), series(temp, "wire 1 reference (°C)")
    assert min(ref0) == pytest.approx(28.0) and max(ref0) == pytest.approx(28.0), "wire 0 holds 28 °C"
    assert min(ref1) == pytest.approx(30.0) and max(ref1) > 35.0, "wire 1 ramps from 30 °C towards 36 °C"
    meas0, meas1 = series(temp, "wire 0 measured (°C)"), series(temp, "wire 1 measured (°C)")
    assert len(meas0) > 100 and len(meas1) > 100
    width = plot(page, "width")
    assert max(series(width, "wire 0 width (ms)")) > 0 and max(series(width, "wire 1 width (ms)")) > 0
    assert series(width, "wire 0 width (ms)") != series(width, "wire 1 width (ms)")

    # After the run: each wire's figures, in the record and in the runs table, as the API has them.
    expect(record).to_have_attribute("data-state", "complete", timeout=15000)
    row = page.locator("#runs tr", has=page.get_by_role("cell", name=str(rid), exact=True))
    assert all(m["rms_temperature_error_C"] is not None for m in done["metrics"]), done["metrics"]
    for w, m in enumerate(done["metrics"]):
        figure = precision3(m["rms_temperature_error_C"])
        expect(record.locator("li").nth(w)).to_contain_text(f"RMS T error {figure} °C")
        cell = row.locator(f"td[data-metric='rms_temperature_error_C'] [data-wire='{w}']")
        expect(cell).to_have_text(f"wire {w}: {figure}")
    wire1 = row.locator("td [data-wire='1']")  # the trajectory, then the controller, then figures
    expect(wire1.nth(0)).to_have_text(f"wire 1: ramp to 36 (#{b['id']})")
    expect(wire1.nth(1)).to_have_text("wire 1: model")

    # The run opened from its CSV: both wires again.
    row.get_by_role("button", name="Open").click()
    expect(page.locator("#viewing")).to_contain_text(f"Showing run {rid}")
    page.wait_for_function("Number(document.querySelector('#chart-temp').dataset.samples) > 1000")
    old = plot(page, "temp")
    assert max(series(old, "wire 1 reference (°C)")) > 35.0
    assert max(series(old, "wire 0 reference (°C)")) == pytest.approx(28.0)
