"""Compute the next item while the caller works on this one: a second thread, one item ahead.

`segment` prepares the next window this way (`MotionSegmenter.prepare`: its events and the
networks that do not depend on the temporal memory) while it finishes this one (the
segmentation net with the memory, the pose refinement), torch on half of its threads in each
(`split_torch_threads`): small networks use two cores poorly, two windows in flight use them
well. The keypoint tracker reads its next frame and masks this way. Measured in
docs/BENCHMARKS.md.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

Item = TypeVar("Item")
Result = TypeVar("Result")

_END = object()


def lookahead(
    fn: Callable[[Item], Result],
    items: Iterable[Item],
    enabled: bool = True,
    initializer: Callable[[], object] | None = None,
) -> Iterator[Result]:
    """fn(item) of every item, in order; while the caller holds one result, fn of the next
    item runs in a background thread (started with `initializer`; none when not `enabled`).
    An exception of fn reaches the caller with the result it belongs to. Closing the iterator
    early waits for the item already in flight."""
    if not enabled:
        yield from map(fn, items)
        return
    remaining = iter(items)
    with ThreadPoolExecutor(1, "evmoseg-lookahead", initializer) as pool:
        first = next(remaining, _END)
        if first is _END:
            return
        future = pool.submit(fn, first)
        for item in remaining:
            result = future.result()
            future = pool.submit(fn, item)
            yield result
        yield future.result()


@contextlib.contextmanager
def split_torch_threads(enabled: bool = True) -> Iterator[Callable[[], object] | None]:
    """Run torch on half of its threads here, and yield the initializer that does the same in a
    lookahead thread (None when not `enabled`: nothing changes); restored on exit."""
    if not enabled:
        yield None
        return
    import torch

    threads = torch.get_num_threads()
    half = max(1, threads // 2)
    torch.set_num_threads(half)
    try:
        yield lambda: torch.set_num_threads(half)
    finally:
        torch.set_num_threads(threads)
