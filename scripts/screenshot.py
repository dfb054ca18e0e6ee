"""Regenerate docs/panel.png: the panel in the middle of a run.

    .venv/bin/python scripts/screenshot.py

Starts `smalab serve` at 4x real time, uploads the paper-like step sequence
through the panel's file input, starts it with the panel's Start button,
waits and takes the screenshot in Debian's chromium (headless).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

from playwright.sync_api import expect, sync_playwright

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.browser.conftest import ARGS, CHROMIUM  # noqa: E402
from tests.server import Server  # noqa: E402


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp, Server(Path(tmp), speed=4.0) as srv, sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        page = browser.new_page(viewport={"width": 1400, "height": 1560})
        page.goto(srv.url + "/")
        expect(page.get_by_text("connected", exact=True)).to_be_visible(timeout=15000)
        page.get_by_label("Trajectory file").set_input_files(str(ROOT / "examples" / "steps_paper.json"))
        expect(page.locator("#selected")).to_contain_text("paper-like steps")
        page.get_by_role("button", name="Start", exact=True).click()
        time.sleep(32.0)  # about 130 s of the run at 4x
        page.get_by_label("whole run").check()
        time.sleep(0.5)
        out = ROOT / "docs" / "panel.png"
        page.screenshot(path=str(out), full_page=False)
        browser.close()
        print(f"wrote {out}")


if __name__ == "__main__":
    main()
