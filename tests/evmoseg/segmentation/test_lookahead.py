"""Preparing the next window ahead: the same results, in order, one item in flight."""

from __future__ import annotations

import threading

import cv2
import numpy as np
import pytest
import torch

from evmoseg.data import open_sequence
from evmoseg.segmentation.config import SegmentConfig
from evmoseg.segmentation.lookahead import lookahead
from evmoseg.segmentation.results import read_windows
from evmoseg.segmentation.run import segment_sequence


def test_results_come_in_order_and_the_next_is_computed_meanwhile():
    started = [threading.Event() for _ in range(4)]
    caller = threading.get_ident()
    threads = []

    def square(i: int) -> int:
        started[i].set()
        threads.append(threading.get_ident())
        return i * i

    results = []
    for i, value in enumerate(lookahead(square, range(4))):
        if i + 1 < 4:  # the caller holds item i: item i + 1 is under way without it
            assert started[i + 1].wait(5)
        results.append(value)
    assert results == [0, 1, 4, 9]
    assert caller not in threads
    assert list(lookahead(square, [])) == []


def test_disabled_runs_in_the_callers_thread():
    assert list(lookahead(lambda i: (i, threading.get_ident()), [1, 2], enabled=False)) == [
        (1, threading.get_ident()),
        (2, threading.get_ident()),
    ]


def test_an_error_reaches_the_caller_and_torch_threads_are_restored():
    threads = torch.get_num_threads()

    def fail_on_two(i: int) -> int:
        if i == 2:
            raise ValueError("bad window 2")
        return i

    seen = []
    with pytest.raises(ValueError, match="bad window 2"):
        for value in lookahead(fail_on_two, range(5)):
            assert torch.get_num_threads() == max(1, threads // 2)
            seen.append(value)
    assert seen == [0, 1]
    assert torch.get_num_threads() == threads


def test_segment_prepares_ahead_to_the_same_results(tiny_data, tiny_checkpoint, tmp_path):
    runs = {}
    for ahead in (True, False):
        cfg = SegmentConfig.model_validate(
            {"prepare_ahead": ahead, "pose_refinement": {"iterations": 3}}
        )
        seq = open_sequence(tiny_data, "ta")
        runs[ahead] = segment_sequence(seq, tiny_checkpoint, tmp_path / str(ahead), cfg, False)
    a, b = (read_windows(runs[k] / "windows.csv") for k in (True, False))
    assert len(a) == 6
    for (t0a, t1a, Ta), (t0b, t1b, Tb) in zip(a, b, strict=True):
        assert (t0a, t1a) == (t0b, t1b)
        np.testing.assert_allclose(Ta, Tb, atol=1e-6)
    for name in ("masks", "probabilities"):
        for pa in sorted((runs[True] / name).glob("*.png")):
            pb = runs[False] / name / pa.name
            assert np.array_equal(cv2.imread(str(pa), -1), cv2.imread(str(pb), -1))
