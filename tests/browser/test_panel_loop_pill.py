"""The header's loop pill (panel review, session 6): its colour follows the loop's recent ticks
and the simulated clock's note, not the health's status alone; the note is said in the pill's
text and title. The late counts of /api/health are the server's whole life: a loop late now
and on time now are told apart from the answers of the last few seconds. The health answers
are the real server's, their loop figures rewritten in the browser (a late loop on demand)."""

from __future__ import annotations

import json
from typing import Any

from playwright.sync_api import Page, Route, expect

from tests.browser import panel_fixtures as fixtures
from tests.server import Server

server, page = fixtures.server, fixtures.page  # the module's server and page

NOTE = "running at 3.41x of the asked 5x: the loop cannot keep up"


def rewrite_health(page: Page, change: dict[str, Any]) -> None:
    """Every /api/health answer from now on with its loop figures changed as `change` says:
    `late_every` (each answer adds 1000 ticks, this many of them late) and `note`."""
    count = {"n": 0}

    def handle(route: Route) -> None:
        response = route.fetch()
        body = response.json()
        count["n"] += 1
        loop = body["loop"]
        loop["ticks"] = 564_166 + 1000 * count["n"]
        loop["late_ticks"] = 371_698 + change["late_every"] * count["n"]
        if loop.get("sim_clock") is not None:
            loop["sim_clock"]["note"] = change["note"]
        route.fulfill(response=response, body=json.dumps(body))

    page.unroute("**/api/health")
    page.route("**/api/health", handle)


def test_the_loop_pill_warns_while_the_loop_is_late_and_says_the_sim_clock_note(
    page: Page, server: Server
) -> None:
    pill = page.locator("#loop")
    # The real server: "late now" from its recent answers (green or amber: the machine is shared).
    expect(pill).to_contain_text("late now", timeout=15000)
    assert server.http.get("/api/health").json()["status"] == "ok"

    # Late for most of its life but on time now (as after a busy spell): green.
    rewrite_health(page, {"late_every": 0, "note": None})
    expect(pill).to_contain_text("late now 0% · since start: p99", timeout=15000)
    expect(pill).to_have_class("pill ok")

    # Half the recent ticks late, the health still "ok": amber, and the title says why.
    rewrite_health(page, {"late_every": 500, "note": None})
    expect(pill).to_contain_text("late now 50%", timeout=15000)
    expect(pill).to_have_class("pill warn")
    assert "woke over 1 ms late" in (pill.get_attribute("title") or "")
    colour = pill.evaluate("e => getComputedStyle(e).backgroundColor")
    assert colour == "rgb(255, 212, 0)", colour

    # The simulated clock's note, though no recent tick is late: amber, said in text and title.
    rewrite_health(page, {"late_every": 0, "note": NOTE})
    expect(pill).to_contain_text(NOTE, timeout=15000)
    expect(pill).to_have_class("pill warn")
    assert f"The simulated clock is {NOTE}." in (pill.get_attribute("title") or "")

    # The real answers again: green once the note is gone (the counts fell: the window starts again).
    page.unroute("**/api/health")
    expect(pill).not_to_contain_text(NOTE, timeout=15000)
