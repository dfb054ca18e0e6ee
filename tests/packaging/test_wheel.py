"""The wheel is the whole instrument (issue 15 §4): built from a copy of the sources
(`pip wheel`, which runs setup.py's panel build: Vite into the wheel as smalab/panel),
installed into a fresh venv that pip fills from the registry, `smalab serve` from that
venv in a folder outside the checkout, and the panel loaded in chromium: its title, its
connection, and a health fetch from the page. Minutes, mostly pip's downloads:
`pytest -m packaging` selects it, `-m "not packaging"` leaves it out."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
import zipfile
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from playwright.sync_api import Browser, expect

from tests.server import free_port

pytestmark = [pytest.mark.packaging, pytest.mark.timeout(900)]

ROOT = Path(__file__).resolve().parents[2]
SOURCES = ("backend", "sim", "hardware", "smalab_root", "frontend")
FILES = ("pyproject.toml", "setup.py", "MANIFEST.in", "README.md", "LICENSE")
PIP_TIMEOUT_S = 600.0  # a fresh venv's downloads on a busy machine


def _run(cmd: list[str], **kw: object) -> subprocess.CompletedProcess[str]:
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=PIP_TIMEOUT_S, **kw)  # type: ignore[call-overload]
    assert p.returncode == 0, f"{cmd} failed:\n{p.stdout[-3000:]}\n{p.stderr[-3000:]}"
    return p  # type: ignore[no-any-return]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The wheel, built from a copy of the sources (never in the checkout itself, whose build/
    holds the editable install), with the panel built into it by setup.py."""
    src = tmp_path_factory.mktemp("src")
    skip = shutil.ignore_patterns("node_modules", "dist", "build", "__pycache__", "*.egg-info")
    for name in SOURCES:
        shutil.copytree(ROOT / name, src / name, ignore=skip)
    for name in FILES:
        shutil.copy2(ROOT / name, src / name)
    # the panel's npm packages as scripts/setup installed them (not downloaded again)
    (src / "frontend" / "node_modules").symlink_to(ROOT / "frontend" / "node_modules")
    out = tmp_path_factory.mktemp("wheels")
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--wheel-dir", str(out), str(src)])
    (whl,) = out.glob("smalab-*.whl")
    assert (src / "frontend" / "dist" / "index.html").exists()  # Vite ran in the build
    return whl


def test_the_wheel_carries_the_panel_and_the_drivers(wheel: Path) -> None:
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
        entry_points = next(z.read(n).decode() for n in names if n.endswith(".dist-info/entry_points.txt"))
    assert "smalab/panel/index.html" in names
    assert any(n.startswith("smalab/panel/assets/") and n.endswith(".js") for n in names)
    assert (
        "[smalab.drivers]" in entry_points and "sim = smalab.hardware.sim_driver:from_setup" in entry_points
    )
    # one import namespace: nothing at the top level but smalab and its metadata
    assert {n.split("/")[0] for n in names} == {"smalab", "smalab-0.1.0.dist-info"}


@pytest.fixture(scope="module")
def venv(wheel: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A fresh venv (no system site-packages) with the wheel installed by pip, dependencies
    and all, from the registry."""
    env_dir = tmp_path_factory.mktemp("venv")
    base = getattr(sys, "_base_executable", sys.executable)
    _run([base, "-m", "venv", str(env_dir)])
    _run([str(env_dir / "bin" / "python"), "-m", "pip", "install", "--quiet", str(wheel)])
    return env_dir


@pytest.fixture
def served(venv: Path, tmp_path: Path) -> Iterator[str]:
    """`smalab serve` from the venv, in a folder outside the checkout, with nothing of it on
    the path; its URL."""
    port = free_port()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env |= {"SMALAB_VISER_PORT": str(free_port()), "PATH": f"{venv / 'bin'}{os.pathsep}{env['PATH']}"}
    log = (tmp_path / "server.log").open("w")
    proc = subprocess.Popen(
        [str(venv / "bin" / "smalab"), "serve", "--port", str(port), "--storage", str(tmp_path / "data")],
        cwd=tmp_path,
        env=env,
        stdout=log,
        stderr=subprocess.STDOUT,
        text=True,
    )
    url = f"http://127.0.0.1:{port}"
    try:
        end = time.monotonic() + 180.0
        while True:
            assert proc.poll() is None, (tmp_path / "server.log").read_text()
            try:
                if httpx.get(f"{url}/api/health", timeout=5).json()["status"] == "ok":
                    break
            except httpx.HTTPError:
                pass
            assert time.monotonic() < end, "the installed server did not become healthy"
            time.sleep(0.2)
        yield url
    finally:
        proc.terminate()
        try:
            proc.wait(20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
        log.close()


def test_the_installed_package_is_the_one_served(venv: Path) -> None:
    code = "import smalab, smalab.backend.api.app as a; print(smalab.__file__); print(a.default_panel_dir())"
    p = _run([str(venv / "bin" / "python"), "-c", code], cwd="/")
    where, panel = p.stdout.split()
    assert Path(where).is_relative_to(venv) and not Path(where).resolve().is_relative_to(ROOT)
    assert Path(panel) == Path(where).parent / "panel"


def test_the_installed_wheel_serves_the_panel_in_chromium(served: str, browser: Browser) -> None:
    page_html = httpx.get(served + "/", timeout=10).text
    assert "The panel is not built" not in page_html
    ctx = browser.new_context()
    try:
        ctx.add_init_script("localStorage.setItem('smalab.show3d', 'off')")
        page = ctx.new_page()
        errors: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(served + "/")
        expect(page).to_have_title("SMA Lab", timeout=15000)
        expect(page.get_by_text("connected", exact=True)).to_be_visible(timeout=30000)
        health = page.evaluate("fetch('/api/health').then(r => r.json())")
        assert health["status"] == "ok" and health["driver"] == "sim", health
        assert not errors, errors
    finally:
        ctx.close()
