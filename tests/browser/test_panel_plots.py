"""The live plots like the tools researchers know (issue 14 §2): one time axis and one cursor
for every plot (moving it over one moves it on all; the store's cursorS set elsewhere draws it
on all), the wall clock beside the run time on hover, wheel zoom and drag pan that turn
"Follow live" off and the toggle that brings it back, and event markers (a gain change)."""

from __future__ import annotations

import re
import time
from typing import Any

from playwright.sync_api import Page, expect

from smalab.backend.storage import runfile
from tests.browser import panel_fixtures as fixtures
from tests.server import Server

server, page = fixtures.server, fixtures.page  # the module's server and page

PLOTS = ("temp", "error", "width", "strain", "stress")
LAST_T = "(() => { const t = window.__smalab.plot('temp').data[0]; return t[t.length - 1] ?? -1; })()"


def cursor(page: Page, which: str) -> dict[str, Any]:
    c: dict[str, Any] = page.evaluate(f"window.__smalab.cursor('{which}')")
    return c


def all_cursors(page: Page) -> dict[str, dict[str, Any]]:
    got: dict[str, dict[str, Any]] = page.evaluate(
        f"Object.fromEntries({list(PLOTS)}.map((w) => [w, window.__smalab.cursor(w)]))"
    )
    return got


def start_run(page: Page, server: Server, hold_s: float = 600) -> dict[str, Any]:
    traj = server.upload({"kind": "steps", "steps": [{"T_C": 45, "hold_s": hold_s}]})
    run = server.start_run(traj["id"])
    server.wait_for(lambda h: h.get("run_id") == run["id"], timeout_s=60)
    # Rows of this run on the plots: a few seconds of its time.
    page.wait_for_function(
        f"window.__smalab.liveRun() === {run['id']} && window.__smalab.plot('temp').data[0].length > 200",
        timeout=60000,
    )
    return run


def wait_until(check: Any, timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not check():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.1)


def test_the_cursor_moves_on_every_plot_and_shows_the_wall_clock(page: Page, server: Server) -> None:
    start_run(page, server)
    for which in PLOTS:
        assert cursor(page, which)["left"] < 0, which  # no cursor yet
    over = page.locator("#chart-width .u-over")
    box = over.bounding_box()
    assert box is not None
    page.mouse.move(box["x"] + box["width"] * 0.5, box["y"] + box["height"] * 0.5)
    t = page.evaluate("window.__smalab.cursorS()")
    assert t is not None and t > 0
    # Every plot's cursor at the same run time (read at one moment: the live data moves on, and
    # a hovered cursor stays at its pixel).
    now = all_cursors(page)
    for which, c in now.items():
        assert c["left"] >= 0, (which, c)
        assert abs(c["t"] - now["temp"]["t"]) < 0.02 * (c["max"] - c["min"]), (which, now)
    # The legend of each plot: the run time and the wall clock (HH:MM:SS.mmm) beside it.
    for which in PLOTS:
        legend = page.locator(f"#chart-{which} .u-legend .u-series").first.locator(".u-value")
        expect(legend).to_have_text(re.compile(r"^\d+\.\d\d s · \d\d:\d\d:\d\d\.\d{3}$"))

    # Someone else (the replay timeline) sets the cursor: every plot draws it there.
    page.mouse.move(5, 5)  # off the plots
    wait_until(lambda: page.evaluate("window.__smalab.cursorS()") is None)
    c0 = cursor(page, "temp")
    mid = (c0["min"] + c0["max"]) / 2
    page.evaluate(f"window.__smalab.cursorS({mid})")
    for which, c in all_cursors(page).items():
        assert c["left"] >= 0 and abs(c["t"] - mid) < 0.05 * (c["max"] - c["min"]), (which, c, mid)
    page.evaluate("window.__smalab.cursorS(null)")
    for which in PLOTS:
        assert cursor(page, which)["left"] < 0, which


def test_wheel_zoom_and_drag_pan_turn_follow_live_off_and_the_toggle_brings_it_back(
    page: Page, server: Server
) -> None:
    start_run(page, server)
    follow = page.get_by_role("button", name="Follow live")
    expect(follow).to_have_attribute("aria-pressed", "true")
    over = page.locator("#chart-temp .u-over")
    box = over.bounding_box()
    assert box is not None
    page.mouse.move(box["x"] + box["width"] * 0.5, box["y"] + box["height"] * 0.5)
    page.mouse.wheel(0, -300)  # zoom in
    expect(follow).to_have_attribute("aria-pressed", "false")
    zoomed = cursor(page, "temp")
    t = page.evaluate("window.__smalab.plot('temp').data[0]")
    assert zoomed["max"] - zoomed["min"] < 0.9 * (t[-1] - t[0]), (zoomed, t[0], t[-1])  # was all of it
    for which in PLOTS:  # every time axis zoomed alike
        c = cursor(page, which)
        assert abs(c["min"] - zoomed["min"]) < 1e-6 and abs(c["max"] - zoomed["max"]) < 1e-6, (which, c)
    page.wait_for_timeout(1500)  # new data comes: the zoomed range stays
    held = cursor(page, "temp")
    assert abs(held["min"] - zoomed["min"]) < 1e-6 and abs(held["max"] - zoomed["max"]) < 1e-6
    # Drag pan to the left (earlier times): the range moves back by about the dragged share.
    x0 = box["x"] + box["width"] * 0.3
    page.mouse.move(x0, box["y"] + 20)
    page.mouse.down()
    page.mouse.move(x0 + box["width"] * 0.2, box["y"] + 20, steps=5)
    page.mouse.up()
    panned = cursor(page, "width")
    assert panned["min"] < held["min"] and panned["max"] < held["max"], (held, panned)
    # Follow live again: the range ends at the newest data.
    follow.click()
    expect(follow).to_have_attribute("aria-pressed", "true")
    page.wait_for_function(
        "(() => { const c = window.__smalab.cursor('temp'); const t = window.__smalab.plot('temp').data[0];"
        " return Math.abs(c.max - t[t.length - 1]) < 0.5; })()",
        timeout=30000,
    )


def test_a_gain_change_draws_a_marker_on_every_plot_with_its_values(page: Page, server: Server) -> None:
    start_run(page, server)
    assert server.http.patch("/api/gains", json={"paper": {"kp": 61}}).status_code == 200
    for which in PLOTS:
        marker = page.locator(f"#chart-{which} .plot-marker.marker-gains").first
        expect(marker).to_have_attribute("title", re.compile(r"gains applied .*kp 61"), timeout=45000)
    server.http.patch("/api/gains", json={"paper": {"kp": 55}})


def test_a_note_at_the_cursor_is_a_marker_and_is_stored_in_the_runs_file(page: Page, server: Server) -> None:
    run = start_run(page, server)
    rid = run["id"]
    box = page.locator("#chart-temp .u-over").bounding_box()
    assert box is not None
    page.mouse.click(box["x"] + box["width"] * 0.5, box["y"] + box["height"] * 0.5)  # pins the cursor
    t = page.evaluate("window.__smalab.cursorS()")
    assert t is not None and t > 0
    page.get_by_label("Note on the plots").fill("clamp slipped")
    page.get_by_role("button", name="Add note").click()
    expect(page.locator("#note-said")).to_contain_text(f"Note added to run {rid} at", timeout=30000)
    for which in PLOTS:
        marker = page.locator(f"#chart-{which} .plot-marker.marker-note")
        expect(marker).to_have_attribute("title", re.compile(r"note: clamp slipped"))
    # Another client's note: drawn live here too (its WebSocket event), once each.
    r = server.http.post(f"/api/runs/{rid}/notes", json={"t_s": 0.5, "text": "from elsewhere"})
    assert r.status_code == 201, r.text
    other = page.locator("#chart-width .plot-marker.marker-note[title*='from elsewhere']")
    expect(other).to_have_count(1, timeout=30000)
    expect(page.locator("#chart-width .plot-marker.marker-note")).to_have_count(2)
    server.http.post(f"/api/runs/{rid}/stop")
    server.wait_run(rid)
    server.wait_for(lambda h: h.get("run_id") is None, timeout_s=60)
    # In the run's file on disk, at the cursor's run time.
    path = server.storage / "runs" / f"run-{rid:06d}.h5"
    events = runfile.read_events(path)
    started = next(e for e in events if e["kind"] == "run_started")
    notes = [e for e in events if e["kind"] == "note"]
    assert [n["text"] for n in notes] == ["clamp slipped", "from elsewhere"]
    assert abs((notes[0]["t_s"] - started["t_s"]) - t) < 0.01, (notes, started, t)
    # Opened as a stored run after a reload: the marker is there, from the run's file.
    page.reload()
    page.get_by_role("button", name=f"Open run {rid}").click()
    expect(page.locator("#viewing")).to_contain_text(f"Showing run {rid}", timeout=30000)
    for text in ("clamp slipped", "from elsewhere"):
        marker = page.locator(f"#chart-temp .plot-marker.marker-note[title*='note: {text}']")
        expect(marker).to_have_count(1, timeout=30000)


def test_live_readouts_and_the_tracking_error_trace(page: Page, server: Server) -> None:
    start_run(page, server)
    temp = page.get_by_role("group", name="wire 0 readouts").get_by_label("wire 0 temperature")
    expect(temp).to_have_text(re.compile(r"^\d+\.\d °C$"), timeout=30000)
    expect(page.get_by_label("wire 0 width", exact=True)).to_have_text(re.compile(r"^\d+\.\d ms$"))
    expect(page.get_by_label("wire 0 strain", exact=True)).to_have_text(re.compile(r"^0\.\d{4}$"))
    # the readouts show the first rows; the error trace has a point once a row has a reference
    # (with a core busy the first rows seen may all be before it): wait for one
    page.wait_for_function(
        "(() => { const e = window.__smalab.plot('error'); return !!e && e.data.length > 1"
        " && e.data[1].some((v) => v !== null && v !== undefined); })()",
        timeout=30000,
    )
    got = page.evaluate(
        "(() => { const t = window.__smalab.plot('temp'); const e = window.__smalab.plot('error');"
        " const shown = document.querySelector('[aria-label=\"wire 0 temperature\"]').textContent;"
        " return { T: t.data, E: e.data, labels: e.labels, shown }; })()"
    )
    at = {t: (r, m) for t, r, m in zip(got["T"][0], got["T"][1], got["T"][2], strict=True)}
    assert got["labels"] == ["wire 0 error (°C)"]
    pairs = [(*at[t], e) for t, e in zip(got["E"][0], got["E"][1], strict=True) if t in at and e is not None]
    assert pairs and all(abs((r - m) - e) < 1e-9 for r, m, e in pairs)  # reference − measured
    assert abs(float(got["shown"].split()[0]) - pairs[-1][1]) < 1.0  # the newest measured °C


def test_a_calibration_runs_segments_are_marked(page: Page, server: Server) -> None:
    plan = {"widths_ms": [10, 30], "idle_s": 1, "hold_s": 10, "cool_s": 10}
    r = server.http.post("/api/calibration/thermal", json=plan)
    assert r.status_code in (200, 201, 202), r.text
    rid = r.json()["run_id"]
    page.wait_for_function(f"window.__smalab.liveRun() === {rid}", timeout=60000)
    markers = page.locator("#chart-temp .plot-marker.marker-calibration")
    expect(markers).to_have_count(2, timeout=30000)  # each width's start, from the job's plan
    expect(markers.nth(0)).to_have_attribute("title", re.compile(r"calibration segment 1 of 2: 10 ms"))
    expect(markers.nth(1)).to_have_attribute("title", re.compile(r"calibration segment 2 of 2: 30 ms"))
    server.http.post(f"/api/calibration/jobs/{rid}/stop")


def test_set_point_steps_and_an_emergency_stop_are_marked(page: Page, server: Server) -> None:
    traj = server.upload({"kind": "steps", "steps": [{"T_C": 40, "hold_s": 2}, {"T_C": 50, "hold_s": 300}]})
    run = server.start_run(traj["id"])
    page.wait_for_function(f"window.__smalab.liveRun() === {run['id']}", timeout=60000)
    step = page.locator("#chart-temp .plot-marker.marker-setpoint")
    expect(step).to_have_count(1, timeout=60000)
    expect(step).to_have_attribute("title", re.compile(r"set point wire 0: 40\.0 → 50\.0 °C"))
    assert abs(float(step.get_attribute("data-t") or "nan") - 2.0) < 0.1
    assert server.http.post("/api/estop").status_code == 200
    stop = page.locator("#chart-width .plot-marker.marker-estop")
    expect(stop).to_have_count(1, timeout=30000)
    expect(stop).to_have_attribute("title", re.compile(r"emergency stop"))


def test_a_note_after_a_reload_during_a_run_goes_at_the_runs_own_time(page: Page, server: Server) -> None:
    run = start_run(page, server)
    rid = run["id"]
    page.wait_for_function(f"{LAST_T} > 5", timeout=60000)
    page.reload()  # the live axis is the run's own time again (from its run_started), 5 s or more in
    expect(page.get_by_text("connected", exact=True)).to_be_visible(timeout=15000)
    page.wait_for_function(f"window.__smalab.liveRun() === {rid} && {LAST_T} > 5", timeout=60000)
    t = page.evaluate(LAST_T)
    page.get_by_label("Note on the plots").fill("after a reload")
    page.get_by_role("button", name="Add note").click()  # no cursor: now
    expect(page.locator("#note-said")).to_contain_text(f"Note added to run {rid} at", timeout=30000)
    marker = page.locator("#chart-temp .plot-marker.marker-note[title*='after a reload']")
    expect(marker).to_have_count(1)
    after = page.evaluate(LAST_T)
    assert t - 0.1 <= float(marker.get_attribute("data-t") or "nan") <= after  # "now" on this axis
    deadline = time.monotonic() + 60
    notes: list[dict[str, Any]] = []
    while not notes and time.monotonic() < deadline:
        events = server.http.get(f"/api/runs/{rid}/events").json()["data"]
        notes = [e for e in events if e["kind"] == "note"]
        time.sleep(0.2)
    assert notes and notes[0]["run_t_s"] >= t - 0.1, (notes, t)  # the run's time
    # and the marker sits at it: the live axis is the run's time after the reload too
    assert abs(float(marker.get_attribute("data-t") or "nan") - notes[0]["run_t_s"]) < 1.0, notes
