"""Window slicing from a Blosc-compressed DSEC events.h5 holding 50 M events.

Reads consecutive 100 ms windows through EventSlicer (decompression included) and prints M events/s
(target >= 20), against a plain h5py read of the same index ranges in the same process and, with
the optional `bench` extra, against evlib: its load_events reads the whole file for any time
range, so it is timed loading the file once and cutting the windows from the loaded table
(tonic reads no DSEC events.h5 of one's own).
"""

from __future__ import annotations

import importlib.util
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np

from evmoseg.data.dsec import EventSlicer
from evmoseg.data.dsec.writer import write_events_h5

N = 50_000_000
RATE = 2_000_000  # events per second: DSEC city driving is ~0.5-5 M ev/s
T_OFFSET = 51_000_000_000


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "events.h5"
        rng = np.random.default_rng(0)
        t = np.sort(rng.integers(0, N // RATE * 1_000_000, N)) + T_OFFSET
        write_events_h5(
            path,
            rng.integers(0, 640, N),
            rng.integers(0, 480, N),
            t,
            rng.integers(0, 2, N),
            t_offset_us=T_OFFSET,
        )
        del t
        print(
            f"events.h5: {N / 1e6:.0f} M events, {path.stat().st_size / 2**20:.0f} MiB (Blosc zstd)"
        )
        slicer = EventSlicer(path)
        windows = [
            (t0, t0 + 100_000) for t0 in range(slicer.start_us, slicer.end_us - 100_000, 100_000)
        ]

        t0 = time.perf_counter()
        total = sum(slicer.get_events(a, b)["t"].size for a, b in windows)
        t_ours = time.perf_counter() - t0

        ranges = [slicer.index_range(a, b) for a, b in windows]
        t0 = time.perf_counter()
        with h5py.File(path) as f:
            for i0, i1 in ranges:
                for name in ("x", "y", "t", "p"):
                    f[f"events/{name}"][i0:i1]
        t_raw = time.perf_counter() - t0

        print(f"  {len(windows)} windows of 100 ms, {total / 1e6:.1f} M events")
        print(f"  EventSlicer.get_events  {total / t_ours / 1e6:6.1f} M ev/s  (target >= 20)")
        print(f"  raw h5py index reads    {total / t_raw / 1e6:6.1f} M ev/s")
        print(f"  ratio                   {t_raw / t_ours:6.2f}x of raw h5py")
        if importlib.util.find_spec("evlib") is None:
            print("  (evlib not installed: pip install -e '.[bench]')")
            return
        t_evlib, n_evlib = evlib_windows(path, windows, slicer.t_offset_us)
        print(f"  evlib load + cut        {n_evlib / t_evlib / 1e6:6.1f} M ev/s")
        print(f"  ratio                   {t_evlib / t_ours:6.2f}x faster than evlib")


def evlib_windows(
    path: Path, windows: list[tuple[int, int]], t_offset_us: int
) -> tuple[float, int]:
    """(seconds, events) to load path with evlib and cut the windows (absolute us) from it."""
    import evlib

    t0 = time.perf_counter()
    table = evlib.load_events(str(path)).collect()
    t_us = table["t"].dt.total_microseconds().to_numpy() + t_offset_us
    total = 0
    for a, b in windows:
        i0, i1 = np.searchsorted(t_us, [a, b])
        total += table.slice(int(i0), int(i1 - i0)).height
    return time.perf_counter() - t0, total


if __name__ == "__main__":
    main()
