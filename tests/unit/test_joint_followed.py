"""A joint run that ended "complete" without its joint doing what was asked says so in its
figures (issue 11 review: the paper controller's run left the joint at 0° and ended complete)."""

from __future__ import annotations

import numpy as np

from smalab.backend.instrument.joint_tables import RMS_WARN_DEG, followed_warnings


def test_a_joint_that_never_moved_is_warned_of() -> None:
    ref = np.linspace(0.0, 15.0, 200)
    still = np.full(200, 0.02)
    rms = float(np.sqrt(np.mean((still - ref) ** 2)))
    warnings = followed_warnings(rms, still, ref)
    assert len(warnings) == 2
    assert "never moved" in warnings[0] and "15.0°" in warnings[0]
    assert f"over {RMS_WARN_DEG:g}°" in warnings[1]


def test_a_joint_that_followed_has_no_warning() -> None:
    ref = np.linspace(0.0, 15.0, 200)
    followed = ref + 0.3 * np.sin(np.arange(200))
    rms = float(np.sqrt(np.mean((followed - ref) ** 2)))
    assert followed_warnings(rms, followed, ref) == []
    held = np.zeros(50)  # a reference that holds: not moving is right
    assert followed_warnings(0.0, held, held) == []
