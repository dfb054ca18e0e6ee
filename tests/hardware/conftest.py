"""The serial board tests' shared fixtures: each runs on the Python emulator and on the firmware in
QEMU (tests/hardware/boards.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.hardware.boards import BACKENDS, build_firmware


@pytest.fixture(scope="session")
def firmware_elf() -> Path:
    """The QEMU image, built once per session (and reused across sessions while its sources stay)."""
    return build_firmware()


@pytest.fixture(params=BACKENDS)
def backend(request: pytest.FixtureRequest) -> str:
    """The board: "emulator" or "qemu" (the image built first)."""
    if request.param == "qemu":
        request.getfixturevalue("firmware_elf")
    return str(request.param)
