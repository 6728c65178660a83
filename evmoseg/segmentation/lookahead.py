"""Prepare the next window while this one is finished.

A window's work splits in two (`MotionSegmenter.prepare` / `finish`): reading its events and
the networks that do not depend on the temporal memory (depth, pose, flow, the motion
compensation), then the segmentation net with the memory and the pose refinement. The first
half of window k+1 runs in a second thread while the caller finishes window k, and torch runs
each half on half of its threads: small networks use two cores poorly, two windows in flight
use them well (measured in docs/BENCHMARKS.md).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

Item = TypeVar("Item")
Result = TypeVar("Result")


def lookahead(
    fn: Callable[[Item], Result], items: Iterable[Item], enabled: bool = True
) -> Iterator[Result]:
    """fn(item) of every item, in order; while the caller holds one result, fn of the next
    item runs in a background thread (none when not `enabled`). An exception of fn reaches
    the caller with the result it belongs to. Closing the iterator early waits for the item
    already in flight."""
    if not enabled:
        yield from map(fn, items)
        return
    import torch

    threads = torch.get_num_threads()
    half = max(1, threads // 2)
    remaining = iter(items)
    try:
        torch.set_num_threads(half)
        with ThreadPoolExecutor(1, "evmoseg-prepare", torch.set_num_threads, (half,)) as pool:
            first = next(remaining, _END)
            if first is _END:
                return
            future = pool.submit(fn, first)
            for item in remaining:
                result = future.result()
                future = pool.submit(fn, item)
                yield result
            yield future.result()
    finally:
        torch.set_num_threads(threads)


_END = object()
