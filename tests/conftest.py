"""One headless Debian chromium for the whole session, driven by Playwright.

Here, not in tests/browser/, because tests in other folders (the wheel's panel in
tests/packaging) need it too, and Playwright's sync API cannot start a second session
while the first one (session-scoped, alive until the end) still runs in this thread."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from playwright.sync_api import Browser, sync_playwright

from tests.browser.conftest import ARGS, CHROMIUM


@pytest.fixture(scope="session")
def browser() -> Iterator[Browser]:
    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS, headless=True)
        yield b
        b.close()
