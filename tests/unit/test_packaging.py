"""The install is one import namespace: `smalab`, with the repo's code folders under it."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

import smalab
from smalab.backend import __version__

ROOT = Path(__file__).resolve().parents[2]
FOLDERS = {"backend": "smalab.backend", "sim": "smalab.sim", "hardware": "smalab.hardware"}


def _config() -> dict[str, object]:
    with (ROOT / "pyproject.toml").open("rb") as f:
        tool = tomllib.load(f)["tool"]["setuptools"]
    assert isinstance(tool, dict)
    return tool


def test_every_python_package_in_the_code_folders_is_installed_under_smalab() -> None:
    listed = set(_config()["packages"])  # type: ignore[arg-type]
    found = {"smalab"}
    for folder, name in FOLDERS.items():
        for init in (ROOT / folder).rglob("__init__.py"):
            rel = init.parent.relative_to(ROOT / folder).parts
            found.add(".".join((name, *rel)))
    assert found == listed, f"pyproject's packages list: missing {found - listed}, stale {listed - found}"


def test_the_folders_map_to_the_namespace() -> None:
    mapping = _config()["package-dir"]
    assert mapping == {"smalab": "smalab_root", **{v: k for k, v in FOLDERS.items()}}


def test_import_smalab_gives_the_version() -> None:
    assert smalab.__version__ == __version__


def test_the_server_serves_the_packaged_panel_first(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from smalab.backend.api import app

    packaged = tmp_path / "panel"
    monkeypatch.setattr(app, "packaged_panel_dir", lambda: packaged)
    assert app.default_panel_dir() == app.PANEL_DIR  # no panel in the package: the checkout's
    packaged.mkdir()
    (packaged / "index.html").write_text("<title>SMA Lab</title>")
    assert app.default_panel_dir() == packaged  # a wheel's own panel
