"""The one build step pyproject.toml cannot say: the built panel goes into the wheel.

`pip install .` (or `pip wheel .`, `python -m build --wheel`) builds the panel with Vite
(`npm ci` when frontend/node_modules is missing, then `npm run build`) and copies
frontend/dist into the wheel as the package data `smalab/panel/`, which the server
serves first (smalab.backend.api.app.default_panel_dir). Without npm, an already built
frontend/dist is taken as it is (the Dockerfile builds it in its Node stage). An
editable install builds nothing: it serves the checkout's frontend/dist (scripts/setup).
Everything else about the package is in pyproject.toml.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent
FRONTEND = ROOT / "frontend"
DIST = FRONTEND / "dist"


def built_panel() -> Path:
    """frontend/dist, built now where npm and the panel's sources are here."""
    npm = shutil.which("npm")
    if npm and (FRONTEND / "package.json").exists():
        if not (FRONTEND / "node_modules").exists():
            subprocess.run(
                [npm, "ci", "--no-audit", "--no-fund", "--loglevel=error"], cwd=FRONTEND, check=True
            )
        subprocess.run([npm, "run", "--silent", "build"], cwd=FRONTEND, check=True, stdout=subprocess.DEVNULL)
    if not (DIST / "index.html").exists():
        raise SystemExit(
            "setup.py: the panel is not built and cannot be here: install Node.js >= 20 with npm "
            "(the build runs `npm run build` in frontend/), or build frontend/dist first"
        )
    return DIST


class BuildPyWithPanel(build_py):
    """build_py, then the built panel copied into the package as smalab/panel."""

    def run(self) -> None:
        super().run()
        if self.editable_mode:
            return
        target = Path(self.build_lib) / "smalab" / "panel"
        if target.exists():
            shutil.rmtree(target)  # never a stale file from an earlier build in the wheel
        shutil.copytree(built_panel(), target)


setup(cmdclass={"build_py": BuildPyWithPanel})
