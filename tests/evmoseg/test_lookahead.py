"""lookahead: the same results, in order, one item in flight; torch threads split and restored."""

from __future__ import annotations

import threading

import pytest
import torch

from evmoseg.lookahead import lookahead, split_torch_threads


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

    def workers_threads(i: int) -> int:
        return torch.get_num_threads()

    seen = []
    with pytest.raises(ValueError, match="bad window 2"), split_torch_threads() as initializer:
        half = max(1, threads // 2)
        assert list(lookahead(workers_threads, [0], initializer=initializer)) == [half]
        for value in lookahead(fail_on_two, range(5), initializer=initializer):
            assert torch.get_num_threads() == half
            seen.append(value)
    assert seen == [0, 1]
    assert torch.get_num_threads() == threads
    with split_torch_threads(enabled=False) as initializer:
        assert initializer is None and torch.get_num_threads() == threads
