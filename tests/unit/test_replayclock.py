"""The replay timeline's clock (pure: the wall clock passed in)."""

from __future__ import annotations

import numpy as np

from smalab.backend.replayclock import ReplayClock, row_at


def test_it_plays_at_its_speed_and_stops_at_the_end() -> None:
    c = ReplayClock(end_s=100.0, t_s=10.0, speed=5.0, at_s=1000.0)
    assert c.now(1000.0) == 10.0
    assert c.now(1002.0) == 20.0  # 2 s of wall time at 5x
    assert c.now(2000.0) == 100.0 and c.ended(2000.0)
    assert not c.ended(1002.0)


def test_pause_holds_the_time_and_play_goes_on_from_it() -> None:
    c = ReplayClock(end_s=100.0, speed=2.0, at_s=0.0)
    c.set(3.0, paused=True)  # at 6 s of run time
    assert c.now(50.0) == 6.0
    c.set(50.0, paused=False)
    assert c.now(51.0) == 8.0


def test_a_seek_moves_it_and_keeps_its_speed_and_pause() -> None:
    c = ReplayClock(end_s=100.0, speed=10.0, paused=True, at_s=0.0)
    c.set(5.0, t_s=42.5)
    assert c.now(99.0) == 42.5 and c.paused and c.speed == 10.0
    c.set(99.0, speed=50.0, paused=False)
    assert c.now(100.0) == 92.5
    c.set(100.0, t_s=500.0)  # clipped to the run
    assert c.now(100.0) == 100.0


def test_the_row_in_force_at_a_time() -> None:
    t = np.arange(5) * 0.002  # ticks at 0, 2, 4, 6, 8 ms
    assert row_at(t, 0.0) == 0
    assert row_at(t, 0.0039) == 1
    assert row_at(t, 0.004) == 2
    assert row_at(t, 1.0) == 4
    assert row_at(t, -1.0) == 0
