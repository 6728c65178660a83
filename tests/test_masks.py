"""Shared motion masks of the applications: which mask a frame or a LiDAR scan gets."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from applications.masks import MotionMasks


def masks_at(times_us):
    stack = [np.full((2, 3), i % 2 == 1) for i in range(len(times_us))]
    files = [Path(f"{i:06d}.png") for i in range(len(times_us))]
    return MotionMasks("test", np.array(times_us), files, stack.__getitem__, (3, 2), 50)


def test_covering_picks_the_window_that_contains_the_time():
    m = masks_at([100, 200, 300])  # windows (0, 100], (100, 200], (200, 300] of 100 us
    assert m.covering(100, 100) is m.read(0)  # the window end belongs to the window
    assert m.covering(101, 100) is m.read(1)
    assert m.covering(1, 100) is m.read(0)
    assert m.covering(0, 100) is None  # (0, 100] does not contain 0
    assert m.covering(301, 100) is None  # after the last window
    assert m.covering(150, 40) is None  # window (160, 200] starts after 150
