"""Several wires' windows in one period, and the antagonistic joint's rule."""

import numpy as np

from smalab.backend.control.joint import JointState, heated_side, joint_step
from smalab.backend.control.schedule import lay_windows, width_ticks


def test_windows_laid_one_after_another() -> None:
    sw = lay_windows([10.0, 20.0, 6.0], 100, 2.0)
    assert sw.shape == (100, 3)
    assert np.flatnonzero(sw[:, 0]).tolist() == list(range(0, 5))
    assert np.flatnonzero(sw[:, 1]).tolist() == list(range(5, 15))
    assert np.flatnonzero(sw[:, 2]).tolist() == list(range(15, 18))
    assert sw.sum(axis=1).max() == 1  # one wire on the supply at a time


def test_widths_resolve_to_ticks_and_scale_to_fit() -> None:
    assert width_ticks([3.1, 0.9], 100, 2.0) == [2, 0]
    ticks = width_ticks([150.0, 150.0], 100, 2.0)  # 150 ticks asked of 100
    assert sum(ticks) <= 100 and ticks[0] == ticks[1] == 50
    sw = lay_windows([150.0, 150.0], 100, 2.0)
    assert sw.sum(axis=1).max() == 1


def test_joint_waits_for_the_hot_wire_to_reach_martensite() -> None:
    mf = (34.5, 34.5)
    s = joint_step(JointState(), 0, (22.0, 22.0), mf)
    assert heated_side(s) == 0
    s = joint_step(s, 1, (55.0, 22.0), mf)  # wire 0 hot: nobody is heated
    assert heated_side(s) is None
    s = joint_step(s, 1, (40.0, 22.0), mf)
    assert heated_side(s) is None
    s = joint_step(s, 1, (34.0, 22.0), mf)  # cooled below M_f: hand over
    assert heated_side(s) == 1
    s = joint_step(s, 1, (30.0, 50.0), mf)
    assert heated_side(s) == 1
