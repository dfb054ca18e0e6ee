"""Panel defects of the new-researcher review (issue 14), on a stored run: its stress plotted
from its file; the linked plots lined up (one time at one x on every plot, by geometry); a note
at the pinned cursor, else at the timeline's time, saying which; the timeline's keyboard step."""

from __future__ import annotations

import re
from typing import Any

import pytest
from playwright.sync_api import Page, expect

from tests.browser import panel_fixtures as fixtures
from tests.server import Server

server, page = fixtures.server, fixtures.page  # the module's server and page

PLOTS = ("temp", "error", "width", "strain", "stress")


@pytest.fixture(scope="module")
def stored(server: Server) -> dict[str, Any]:
    """A finished 20 s run of two steps (45 then 55 °C)."""
    traj = server.upload(
        {
            "kind": "steps",
            "name": "two steps",
            "steps": [{"T_C": 45, "hold_s": 10}, {"T_C": 55, "hold_s": 10}],
        }
    )
    rid = server.start_run(traj["id"])["id"]
    run = server.wait_run(rid, timeout_s=120)
    assert run["state"] == "complete", run
    return run


def open_run(page: Page, rid: int) -> None:
    page.get_by_role("button", name=f"Open run {rid}", exact=True).click(timeout=30000)
    expect(page.locator("#viewing")).to_contain_text(f"Showing run {rid}", timeout=30000)
    expect(page.locator("#tl-time")).to_have_text("t = 0.0 of 20.0 s", timeout=30000)


def test_a_stored_runs_stress_is_plotted_from_its_file(
    page: Page, server: Server, stored: dict[str, Any]
) -> None:
    rid = stored["id"]
    api = server.http.get(f"/api/runs/{rid}/stress").json()
    sensed = [v for v in api["stress_MPa"][0] if v is not None]
    assert len(api["t_s"]) >= 90 and sensed, api  # one row per 200 ms period, some sensed
    open_run(page, rid)
    stress = page.locator("#chart-stress")
    expect(stress).not_to_have_attribute("data-sensed", "0", timeout=30000)
    drawn = page.evaluate("window.__smalab.plot('stress')")
    assert drawn["labels"][0].startswith("σ wire 0") and "MPa" in drawn["labels"][0]
    sigma = [v for v in drawn["data"][1] if v is not None]
    assert sigma and min(sigma) >= min(sensed) - 1e-6 and max(sigma) <= max(sensed) + 1e-6
    c = page.evaluate("window.__smalab.cursor('stress')")
    assert c["min"] < 1 and c["max"] > 19, c  # the run's time axis, not 0-1 or 0-60


def cursor_x(page: Page) -> dict[str, float]:
    """Each plot's cursor x on the page (px): its plot area's left plus the cursor's left."""
    got: dict[str, float] = page.evaluate(
        f"""Object.fromEntries({list(PLOTS)}.map((w) => {{
          const over = document.querySelector('#chart-' + w + ' .u-over');
          return [w, over.getBoundingClientRect().left + window.__smalab.cursor(w).left];
        }}))"""
    )
    return got


def test_the_linked_plots_put_one_time_at_one_x(page: Page, stored: dict[str, Any]) -> None:
    open_run(page, stored["id"])
    expect(page.locator("#chart-stress")).not_to_have_attribute("data-sensed", "0", timeout=30000)
    for t in (3.0, 10.0, 17.5):
        page.evaluate(f"window.__smalab.cursorS({t})")
        xs = cursor_x(page)
        assert max(xs.values()) - min(xs.values()) <= 2, (t, xs)
    # A hover on one plot: the cursor on the others at the same x.
    box = page.locator("#chart-strain .u-over").bounding_box()
    assert box is not None
    page.mouse.move(box["x"] + box["width"] * 0.37, box["y"] + box["height"] * 0.5)
    page.wait_for_function("window.__smalab.cursorS() !== null")
    xs = cursor_x(page)
    assert max(xs.values()) - min(xs.values()) <= 2, xs
    # The set-point step at 10 s: its marker at one x on every plot.
    marks: list[float] = page.evaluate(
        f"""{list(PLOTS)}.map((w) => {{
          const m = [...document.querySelectorAll('#chart-' + w + ' .plot-marker.marker-setpoint')]
            .find((el) => Math.abs(Number(el.dataset.t) - 10) < 0.5);
          return m ? m.getBoundingClientRect().left : NaN;
        }})"""
    )
    assert all(m == m for m in marks) and max(marks) - min(marks) <= 2, marks


def test_a_note_goes_at_the_pinned_cursor_else_the_timelines_time(
    page: Page, server: Server, stored: dict[str, Any]
) -> None:
    rid = stored["id"]
    open_run(page, rid)
    expect(page.get_by_label("Note on the plots")).to_have_attribute(
        "placeholder", re.compile("pinned cursor")
    )
    page.get_by_role("slider", name="Run time (s)").fill("12.5")
    expect(page.locator("#tl-time")).to_have_text("t = 12.5 of 20.0 s")
    # A hover elsewhere on the way to the button does not move the note.
    box = page.locator("#chart-temp .u-over").bounding_box()
    assert box is not None
    page.mouse.move(box["x"] + box["width"] * 0.2, box["y"] + box["height"] * 0.5)
    page.get_by_label("Note on the plots").fill("at the timeline")
    page.get_by_role("button", name="Add note").click()
    said = page.locator("#note-said")
    expect(said).to_have_text(f"Note added to run {rid} at 12.50 s (the timeline's time).", timeout=30000)
    # A click pins the cursor: the note goes there, wherever the mouse goes after.
    box = page.locator("#chart-temp .u-over").bounding_box()  # the page may have scrolled
    assert box is not None
    page.mouse.move(box["x"] + box["width"] * 0.8, box["y"] + box["height"] * 0.5)
    page.wait_for_function("(window.__smalab.cursorS() ?? 12.5) > 14")
    page.mouse.down()
    page.mouse.up()
    pinned = page.evaluate("window.__smalab.cursorS()")
    assert pinned is not None and abs(pinned - 12.5) > 2, pinned
    page.get_by_label("Note on the plots").fill("at the pin")
    page.get_by_role("button", name="Add note").click()
    expect(said).to_contain_text("(the pinned cursor).", timeout=30000)
    expect(said).to_contain_text(f"Note added to run {rid} at {pinned:.2f} s")
    notes = [e for e in server.http.get(f"/api/runs/{rid}/events").json()["data"] if e["kind"] == "note"]
    got = {n["text"]: n["run_t_s"] for n in notes}
    assert abs(got["at the timeline"] - 12.5) < 0.01 and abs(got["at the pin"] - pinned) < 0.01, got


def test_the_timeline_steps_a_sensible_time_by_keyboard(page: Page, stored: dict[str, Any]) -> None:
    open_run(page, stored["id"])
    bar = page.get_by_role("slider", name="Run time (s)")
    readout = page.locator("#tl-time")
    bar.focus()
    bar.press("ArrowRight")  # 1/200 of the 20 s run: 0.1 s (was 0.01 s)
    expect(readout).to_have_text("t = 0.1 of 20.0 s")
    bar.press("PageUp")  # ten steps
    expect(readout).to_have_text("t = 1.1 of 20.0 s")
    bar.press("PageDown")
    bar.press("ArrowLeft")
    expect(readout).to_have_text("t = 0.0 of 20.0 s")
    bar.press("End")
    expect(readout).to_have_text("t = 20.0 of 20.0 s")
