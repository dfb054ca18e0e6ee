"""The polynomial editor (issue 14 §1): a refused polynomial is drawn with its problems marked;
every problem is listed (not only the first the server finds); `38, 2` is refused for its
heating rate; the words name a control the panel has (Allow fast heating); a sample interval
longer than the duration is refused."""

from __future__ import annotations

from playwright.sync_api import Page, expect

from tests.browser import panel_fixtures as fixtures
from tests.server import Server

server, page = fixtures.server, fixtures.page  # the module's server and page


def preview(page: Page, coefs: str, duration: str, sample: str = "2") -> None:
    page.get_by_label("Coefficients c0, c1, …").fill(coefs)
    page.get_by_label("Duration (s)").fill(duration)
    page.get_by_label("Sample interval (s)").fill(sample)
    page.get_by_role("button", name="Preview").click()


def test_a_refused_polynomial_is_drawn_with_every_problem(page: Page, server: Server) -> None:
    page.get_by_text("Polynomial editor").click()
    preview(page, "38, 2", "120")
    problems = page.get_by_role("list", name="Trajectory problems").get_by_role("listitem")
    expect(problems.first).to_contain_text("heating at 2 °C/s", timeout=10000)
    expect(problems.first).to_contain_text("quasi-static")
    expect(problems).to_have_count(2)  # the rate from t = 0 s, and the rig's limit later
    expect(problems.nth(1)).to_contain_text("above the rig's limit")
    words = " ".join(problems.all_inner_texts())
    assert "set allow_fast" not in words
    assert "Allow fast heating" in words
    drawn = page.evaluate("window.__smalab.plot('preview')")
    labels, data = drawn["labels"], drawn["data"]
    ref = data[1 + labels.index("reference (°C)")]
    marks = data[1 + labels.index("problem")]
    assert len(ref) >= 60 and ref[0] == 38  # the refused curve, not the previous one
    assert ref[10] == 38 + 2 * data[0][10]
    assert sum(v is not None for v in marks) >= 10  # its problems marked on it


def test_allow_fast_heating_and_a_sample_longer_than_the_duration(page: Page, server: Server) -> None:
    page.get_by_text("Polynomial editor").click()
    preview(page, "38, 2", "10", sample="20")
    problems = page.get_by_role("list", name="Trajectory problems")
    expect(problems).to_contain_text("sample interval 20 s is longer than the duration 10 s")
    preview(page, "38, 2", "20")
    expect(problems).to_contain_text("quasi-static")
    page.get_by_label("Allow fast heating").check()
    page.get_by_role("button", name="Preview").click()
    expect(problems.get_by_role("listitem")).to_have_count(0)
    page.get_by_role("button", name="Use this trajectory").click()
    expect(page.locator("#selected")).to_contain_text("polynomial (editor)")
    tid = max(t["id"] for t in server.http.get("/api/trajectories").json()["data"])
    assert server.http.get(f"/api/trajectories/{tid}").json()["spec"]["allow_fast"] is True


def test_a_duration_far_over_the_limit_is_refused_in_words(page: Page, server: Server) -> None:
    """1e12 s at 2 s samples: the page sampled it itself and hung, saying nothing."""
    page.get_by_text("Polynomial editor").click()
    preview(page, "38, x", "120")  # a problem listed first: it must not stay
    problems = page.get_by_role("list", name="Trajectory problems")
    expect(problems).to_contain_text('"x" is not a number')
    preview(page, "38, 0.1", "1e12")
    expect(problems).to_contain_text("the limit is 86400 s", timeout=15000)
    expect(problems).not_to_contain_text("is not a number")
