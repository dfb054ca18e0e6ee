"""Take the README's screenshots of the panel at 1440x900, 1024x768 and 390x844.

    .venv/bin/python scripts/screenshots.py [--out docs/screenshots]

Starts a real `smalab serve` (the simulated rig at 10x real time, in a temporary storage
folder), runs a short step trajectory to its end over the API, then in Debian's chromium
(headless) opens the panel at each size, opens that run from the runs table and scrubs its
timeline half way, and writes docs/screenshots/panel-<width>x<height>.png: what fits the
window, from the top of the page (on a phone: from the plots that Open scrolls to). The 3D
view stays off, as the panel starts it where WebGL is drawn in software (headless chromium).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from playwright.sync_api import Page, expect, sync_playwright

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.browser.conftest import ARGS, CHROMIUM  # noqa: E402
from tests.server import Server  # noqa: E402

SIZES = [(1440, 900), (1024, 768), (390, 844)]
STEPS = {
    "kind": "steps",
    "name": "three steps",
    "steps": [{"T_C": 38, "hold_s": 20}, {"T_C": 50, "hold_s": 25}, {"T_C": 43, "hold_s": 25}],
}


def shoot(page: Page, url: str, run_id: int, out: Path) -> None:
    page.goto(url + "/")
    expect(page.get_by_text("connected", exact=True)).to_be_visible(timeout=30000)
    expect(page.locator("#cal-active")).not_to_have_text("—", timeout=30000)
    page.get_by_role("button", name=f"Open run {run_id}", exact=True).click()
    expect(page.locator("#viewing")).to_contain_text(f"Showing run {run_id}", timeout=30000)
    page.wait_for_function("Number(document.querySelector('#chart-temp').dataset.samples) > 0", timeout=30000)
    end = float(page.locator("#tl-scrub").get_attribute("max") or 0)
    page.get_by_role("slider", name="Run time (s)").fill(f"{end / 2:.2f}")
    if page.viewport_size and page.viewport_size["width"] >= 760:
        page.evaluate("window.scrollTo(0, 0)")
    else:  # one column on a phone: the plots' top (the slider's fill scrolled to the timeline)
        page.evaluate("document.querySelector('#plots').scrollIntoView()")
    page.wait_for_timeout(800)  # the plots' last redraw
    page.screenshot(path=str(out), full_page=False)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "screenshots")
    out_dir: Path = ap.parse_args().out
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp, Server(Path(tmp), speed=10.0) as srv, sync_playwright() as pw:
        traj = srv.upload(STEPS)
        run = srv.wait_run(srv.start_run(traj["id"], preheat=True)["id"], timeout_s=120)
        if run["state"] != "complete":
            raise SystemExit(f"the run ended {run['state']}: {run['reason']}")
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        try:
            for width, height in SIZES:
                ctx = browser.new_context(viewport={"width": width, "height": height})
                try:
                    path = out_dir / f"panel-{width}x{height}.png"
                    shoot(ctx.new_page(), srv.url, run["id"], path)
                    print(f"wrote {path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}")
                finally:
                    ctx.close()
        finally:
            browser.close()


if __name__ == "__main__":
    main()
