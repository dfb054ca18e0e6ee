"""The live plots keep the run at an emergency stop (issue 14 §1). The race: the end of a run
reaches the panel (its health poll, its run_ended event) before the run's last telemetry rows;
a panel that took "a row of a run other than the live one" for a new run cleared its plots
there, and the time axis restarted at 0 with a fraction of a second of data. The test makes
the race certain: it holds the telemetry back from the moment of the stop until the panel has
been told the run ended, then lets the held rows through."""

from __future__ import annotations

import json
from collections.abc import Iterator

import pytest
from playwright.sync_api import Browser, Page, WebSocketRoute, expect

from tests.browser.conftest import ROOT, panel_page
from tests.server import Server


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    assert (ROOT / "frontend" / "dist" / "index.html").exists(), "build the panel: ./scripts/setup"
    with Server(tmp_path_factory.mktemp("estop"), speed=5.0) as srv:
        yield srv


class HeldTelemetry:
    """Between the page and /ws/telemetry: passes every message, except that while `hold` is
    set it keeps the telemetry batches (events still pass) until release()."""

    def __init__(self) -> None:
        self.hold = False
        self.held: list[str | bytes] = []
        self.page_ws: WebSocketRoute | None = None

    def route(self, ws: WebSocketRoute) -> None:
        server = ws.connect_to_server()
        self.page_ws = ws

        def from_server(msg: str | bytes) -> None:
            if self.hold and isinstance(msg, str) and json.loads(msg).get("type") == "telemetry":
                self.held.append(msg)
            else:
                ws.send(msg)

        server.on_message(from_server)
        ws.on_message(lambda msg: server.send(msg))

    def release(self) -> None:
        self.hold = False
        assert self.page_ws is not None
        for msg in self.held:
            self.page_ws.send(msg)
        self.held.clear()


def times(page: Page) -> list[float]:
    t: list[float] = page.evaluate("window.__smalab.plot('temp').data[0]")
    return t


def test_an_emergency_stop_keeps_the_runs_plots(browser: Browser, server: Server) -> None:
    held = HeldTelemetry()
    name = "test_an_emergency_stop_keeps_the_runs_plots"
    with panel_page(browser, server.url, name, show_3d=False) as page:
        page.route_web_socket("**/ws/telemetry", held.route)
        page.reload()  # the socket again, through the route
        expect(page.get_by_text("connected", exact=True)).to_be_visible(timeout=15000)
        traj = server.upload({"kind": "steps", "name": "hold", "steps": [{"T_C": 45, "hold_s": 300}]})
        run = server.start_run(traj["id"])
        page.wait_for_function("(window.__smalab.plot('temp').data[0].at(-1) ?? 0) > 5", timeout=60000)
        held.hold = True
        before = times(page)
        # The run's first rows are there too, whichever of them and its run_started came first
        # (a run_started after its rows cleared them: the plots began at 0.08-0.11 s).
        assert before[0] < 0.05, before[:3]
        page.get_by_role("button", name="Emergency stop").click()
        # The panel learns the run ended (health, events) while its last rows are held back.
        expect(page.locator("#trip")).to_contain_text("emergency stop", timeout=30000)
        expect(page.locator("#progress")).to_have_text("No run.", timeout=30000)
        page.wait_for_timeout(1500)  # more batches held: the run's last rows and the idle ones after
        assert held.held, "no telemetry was held back"
        held.release()
        for _ in range(20):  # watch the plots take the held rows and the ones after (2 s)
            page.wait_for_timeout(100)
            t = times(page)
            assert t, "the plots were emptied"
            # the run from its start, at least as far as before: the live rows, or once the
            # run's end is known the whole run from its file (kept on the plots as if opened)
            restarted = f"the plots restarted: t from {t[0]} s to {t[-1]} s"
            assert t[0] <= before[0] + 0.01 and t[-1] >= before[-1] - 0.01, restarted
        assert server.http.get(f"/api/runs/{run['id']}").json()["state"] == "tripped"
    server.http.post("/api/reset")


def test_a_stored_runs_emergency_stop_and_end_are_marked(browser: Browser, server: Server) -> None:
    """The trip and the run's end come a tick after the run's last row: opened from the runs
    list, the run's plots still mark both (they fell past the time axis's end and were hidden)."""
    name = "test_a_stored_runs_emergency_stop_and_end_are_marked"
    with panel_page(browser, server.url, name, show_3d=False) as page:
        traj = server.upload({"kind": "steps", "name": "hold", "steps": [{"T_C": 45, "hold_s": 300}]})
        run = server.start_run(traj["id"])
        server.wait_for(lambda h: h["run_id"] == run["id"], timeout_s=60)
        page.wait_for_timeout(1000)  # some rows recorded
        server.http.post("/api/estop")
        assert server.wait_run(run["id"])["state"] == "tripped"
        events = server.http.get(f"/api/runs/{run['id']}/events").json()["data"]
        estop = next(e for e in events if e["kind"] == "tripped")
        page.reload()
        page.get_by_role("button", name=f"Open run {run['id']}").click()
        expect(page.locator("#viewing")).to_contain_text(f"Showing run {run['id']}", timeout=30000)
        t_last = page.evaluate("window.__smalab.plot('temp').data[0].at(-1)")
        assert estop["run_t_s"] >= t_last, (estop["run_t_s"], t_last)  # the case this test is for
        for kind in ("estop", "end"):
            expect(page.locator(f"#chart-temp .plot-marker.marker-{kind}")).to_be_visible(timeout=30000)
    server.http.post("/api/reset")
