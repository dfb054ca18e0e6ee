"""Shared by the browser tests: the chromium set-up and the panel page (the one browser of the
session is `tests/conftest.py`'s `browser` fixture)."""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from playwright.sync_api import Browser, Page, expect

ROOT = Path(__file__).resolve().parents[2]
ARTIFACTS = ROOT / "test-artifacts"
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


@contextmanager
def panel_page(browser: Browser, url: str, name: str, *, show_3d: bool = True) -> Iterator[Page]:
    """The panel open and connected; on leaving, a screenshot to test-artifacts/<name>.png
    and a failure if the page raised. show_3d=False starts it with the 3D view off
    (the panel remembers the switch): headless chromium draws WebGL in software. show_3d=True
    is the user's choice to show it anyway (where no choice is stored, the panel starts it off
    in a software renderer)."""
    ctx = browser.new_context(viewport={"width": 1400, "height": 1000})
    if not show_3d:
        ctx.add_init_script("localStorage.setItem('smalab.show3d', 'off')")
    else:  # chosen on (headless chromium's WebGL is software: the panel would start it off)
        ctx.add_init_script(
            "localStorage.getItem('smalab.show3d') ?? localStorage.setItem('smalab.show3d', 'on')"
        )
    pg = ctx.new_page()
    errors: list[str] = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.goto(url + "/")
    expect(pg.get_by_text("connected", exact=True)).to_be_visible(timeout=15000)
    yield pg
    ARTIFACTS.mkdir(exist_ok=True)
    pg.screenshot(path=str(ARTIFACTS / f"{name}.png"), full_page=True)
    ctx.close()
    assert not errors, errors
