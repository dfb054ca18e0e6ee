"""A refused gain is said next to its field (issue 14 review): typing a hostile value into Kp
and pressing Enter marks the field invalid (aria-invalid), says why with the range beside it,
puts the value in force back, and sends nothing."""

from __future__ import annotations

from playwright.sync_api import Page, expect

from tests.browser import panel_fixtures as fixtures
from tests.server import Server

server, page = fixtures.server, fixtures.page  # the module's server and page


def test_refused_gain_says_why_beside_the_field(page: Page, server: Server) -> None:
    kp = page.get_by_label("Kp", exact=True)
    in_force = server.http.get("/api/gains").json()["paper"]["kp"]
    expect(kp).to_have_value(str(in_force).removesuffix(".0"), timeout=15000)
    why = page.locator("#gain-kp-why")
    for hostile, words in [
        ("1e308", "Kp must be between"),
        ("NaN", "is not a number"),
        ("-5", "Kp must be between"),
        ("99999999", "Kp must be between"),
    ]:
        kp.fill(hostile)
        kp.press("Enter")
        expect(kp).to_have_attribute("aria-invalid", "true")
        expect(why).to_be_visible()
        expect(why).to_contain_text(words)
        expect(why).to_contain_text(f'"{hostile}" was not applied')
        expect(why).to_contain_text("ms/°C")  # the range, with its unit, in words
        expect(kp).to_have_value(str(in_force).removesuffix(".0"))  # the value in force again
        # the field's description is the reason (what a screen reader says with it)
        assert kp.get_attribute("aria-describedby") == "gain-kp-why"
        assert server.http.get("/api/gains").json()["paper"]["kp"] == in_force  # nothing sent
    # A good value clears the marking.
    kp.fill("56")
    kp.press("Enter")
    expect(kp).not_to_have_attribute("aria-invalid", "true")
    expect(why).to_be_hidden()
    expect(kp).to_have_value("56", timeout=30000)
    server.http.patch("/api/gains", json={"paper": {"kp": in_force}})


def test_save_as_preset_takes_its_name_from_a_field_not_a_prompt(page: Page) -> None:
    dialogs: list[str] = []
    page.on("dialog", lambda d: (dialogs.append(d.message), d.dismiss()))
    expect(page.get_by_label("Kp", exact=True)).not_to_have_value("", timeout=15000)
    save = page.locator("#preset-save")
    save.click()
    expect(page.locator("#preset-said")).to_have_text("Name the preset first.")
    page.get_by_label("Gains preset name").fill("warm wire")
    save.click()
    expect(page.locator("#preset-said")).to_have_text('Saved preset "warm wire".')
    expect(page.locator("#presets option", has_text="warm wire")).to_have_count(1)
    assert dialogs == []
