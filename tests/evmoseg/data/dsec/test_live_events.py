"""A live events.h5: written as it is recorded, followed by a reader while it grows."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from evmoseg.data.dsec.events import EventSlicer
from evmoseg.data.dsec.writer import EventsH5Writer, write_events_h5
from evmoseg.errors import DataError

T0 = 5_000_000


def chunk(a_us: int, b_us: int, step: int = 7):
    t = np.arange(a_us, b_us, step, dtype=np.int64)
    return t % 64, t % 48, t, t % 2


def test_a_reader_follows_the_file_and_the_closed_file_is_a_dsec_file(tmp_path):
    path = tmp_path / "events.h5"
    writer = EventsH5Writer(path, T0, live=True)
    reader = EventSlicer(path, live=True)
    assert reader.end_us < reader.start_us  # nothing complete yet: no window
    writer.append(*chunk(T0, T0 + 49_500), complete_to_us=T0 + 50_000)
    assert reader.refresh() and reader.end_us == T0 + 50_000
    window = reader.get_events(T0 + 40_000, T0 + 50_000)
    t = chunk(T0, T0 + 49_500)[2]
    np.testing.assert_array_equal(window["t"], t[t >= T0 + 40_000])
    # no event for a while: the driver's clock still completes the milliseconds
    writer.append(*chunk(0, 0), complete_to_us=T0 + 60_000)
    assert reader.refresh() and reader.end_us == T0 + 60_000
    assert not reader.refresh()  # nothing new
    writer.append(*chunk(T0 + 60_000, T0 + 80_000))  # without a clock: up to its last event
    reader.refresh()
    assert reader.end_us == T0 + 79_000
    writer.close(T0 + 80_000)
    reference = tmp_path / "reference.h5"
    x, y, t, p = (
        np.concatenate(a)
        for a in zip(chunk(T0, T0 + 49_500), chunk(T0 + 60_000, T0 + 80_000), strict=True)
    )
    write_events_h5(reference, x, y, t, p, T0, end_us=T0 + 80_000)
    with h5py.File(path) as a, h5py.File(reference) as b:
        for name in ("events/x", "events/y", "events/t", "events/p", "ms_to_idx", "t_offset"):
            np.testing.assert_array_equal(a[name][()], b[name][()])


def test_events_must_come_before_the_time_they_complete(tmp_path):
    writer = EventsH5Writer(tmp_path / "events.h5", T0, live=True)
    with pytest.raises(DataError, match="complete_to_us"):
        writer.append(*chunk(T0, T0 + 1000), complete_to_us=T0 + 990)
    writer.close(T0 + 2000)
