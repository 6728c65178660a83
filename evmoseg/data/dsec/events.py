"""DSEC `events.h5` slicer with the window semantics of the official DSEC `EventSlicer`.

File layout: `/events/{x,y,t,p}`, `/ms_to_idx`, `/t_offset`, Blosc-compressed (hdf5plugin must be
imported before h5py opens the file). `events/t` is in microseconds relative to the recording;
adding `/t_offset` gives the clock of images, flow and disparity.

`ms_to_idx[ms] == searchsorted(t, ms * 1000, side="left")`, ms counted from t = 0 of `events/t`.
Worked example: t = [0, 500, 2100, 5000, 5000, 7100, 7200, 7200, 8100, 9000] gives
ms_to_idx = [0, 2, 2, 3, 3, 3, 5, 5, 8, 9]. A window [t_start_us, t_end_us) reads only the index
range ms_to_idx[floor(start / 1000)] : ms_to_idx[ceil(end / 1000)] and trims it exactly.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

import h5py
import hdf5plugin  # noqa: F401  (registers the Blosc filter with h5py)
import numpy as np

from evmoseg.errors import DataError, WindowError
from evmoseg.events.array import Events, polarity_to_sign

log = logging.getLogger(__name__)

_DATASETS = ("events/x", "events/y", "events/t", "events/p", "ms_to_idx")


class EventSlicer:
    """Half-open time-window access to one DSEC `events.h5`, reading only the needed index range.

    The h5 file is opened lazily on first access and reopened after a fork, so one slicer can be
    handed to DataLoader worker processes. Metadata is read at construction and, for a `live`
    file (one that a recorder is still writing in HDF5's single-writer / multiple-reader mode,
    as `EventsH5Writer(live=True)`), again by `refresh()`: the recording then ends where its
    ms_to_idx ends so far.
    """

    def __init__(self, path: str | Path, live: bool = False):
        self.path = Path(path)
        self.live = live
        self._file: h5py.File | None = None
        self._pid: int | None = None
        if not self.path.is_file():
            raise DataError(self.path, "events file not found")
        try:
            if live:  # the handle stays open: refresh() reads through it
                self._read_header(self._h5())
            else:
                with h5py.File(self.path, "r") as f:
                    self._read_header(f)
        except DataError:
            raise
        except (OSError, KeyError, ValueError) as e:
            raise DataError(self.path, f"cannot read as HDF5 events file ({e})") from e

    def _read_header(self, f: h5py.File) -> None:
        """Check the datasets, read t_offset and the index from the open file f."""
        missing = [name for name in _DATASETS if name not in f]
        if missing:
            raise DataError(self.path, f"missing dataset(s) {', '.join(missing)}")
        if "t_offset" in f:
            self.t_offset_us = int(np.asarray(f["t_offset"]).item())
        else:
            log.warning("%s: no /t_offset dataset, assuming 0", self.path)
            self.t_offset_us = 0
        self._read_index(f)

    def _read_index(self, f: h5py.File) -> None:
        """Read the sizes, ms_to_idx and the first and last event time from the open file f."""
        sizes = {f[name].shape[0] for name in _DATASETS[:4]}
        if len(sizes) != 1 and not self.live:  # a live file grows one dataset at a time
            raise DataError(self.path, "events/x, y, t, p have different lengths")
        self._num_events = min(sizes)
        self._ms_to_idx = np.asarray(f["ms_to_idx"], dtype=np.int64)
        if self._ms_to_idx.ndim != 1 or (self._ms_to_idx.size == 0 and not self.live):
            raise DataError(self.path, "ms_to_idx must be a non-empty 1-D array")
        if self.live and self._ms_to_idx.size:  # only what the index covers is complete
            self._num_events = min(self._num_events, int(self._ms_to_idx[-1]))
        t = f["events/t"]
        self._t_first = int(t[0]) if self._num_events else 0
        self._t_last = int(t[self._num_events - 1]) if self._num_events else 0
        if np.any(np.diff(self._ms_to_idx) < 0) or (
            self._ms_to_idx.size and self._ms_to_idx[-1] > min(sizes)
        ):
            raise DataError(self.path, "ms_to_idx is not a non-decreasing index into events")

    def refresh(self) -> bool:
        """Live: read how far the recording has grown; True if its ms_to_idx did."""
        if not self.live:
            return False
        f = self._h5()
        before = self._ms_to_idx.size
        try:
            for name in _DATASETS:
                f[name].refresh()
            self._read_index(f)
        except (OSError, KeyError, ValueError) as e:
            raise DataError(self.path, f"cannot follow the live events file ({e})") from e
        return self._ms_to_idx.size > before

    @property
    def num_events(self) -> int:
        return self._num_events

    @property
    def start_us(self) -> int:
        """First absolute microsecond a window may start at (t = 0 of the file)."""
        return self.t_offset_us

    @property
    def end_us(self) -> int:
        """Last absolute microsecond (exclusive) a window may end at: covered by ms_to_idx."""
        return self.t_offset_us + (self._ms_to_idx.size - 1) * 1000

    @property
    def first_event_us(self) -> int:
        return self.t_offset_us + self._t_first

    @property
    def last_event_us(self) -> int:
        return self.t_offset_us + self._t_last

    def _h5(self) -> h5py.File:
        if self._file is None or self._pid != os.getpid():
            # A handle inherited through fork is not safe to use: open a fresh one per process.
            live = {"libver": "latest", "swmr": True} if self.live else {}
            self._file = h5py.File(self.path, "r", **live)
            self._pid = os.getpid()
        return self._file

    def close(self) -> None:
        if self._file is not None and self._pid == os.getpid():
            self._file.close()
        self._file = None

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_file"] = None
        return state

    def _check_window(self, t_start_us: int, t_end_us: int) -> None:
        if t_end_us < t_start_us:
            raise WindowError(
                self.path, f"window end {t_end_us} us is before start {t_start_us} us"
            )
        if t_start_us < self.start_us or t_end_us > self.end_us:
            raise WindowError(
                self.path,
                f"window [{t_start_us}, {t_end_us}) us is outside the recording "
                f"[{self.start_us}, {self.end_us}) us that ms_to_idx covers",
            )

    def _read(self, name: str, lo: int, hi: int) -> np.ndarray:
        try:
            return self._h5()[name][lo:hi]
        except OSError as e:
            raise DataError(self.path, f"cannot read {name}[{lo}:{hi}] ({e})") from e

    def _slice_t(self, t_start_us: int, t_end_us: int) -> tuple[int, int, np.ndarray]:
        """Exact index range [i0, i1) of the window and its relative times."""
        self._check_window(t_start_us, t_end_us)
        rel_start = t_start_us - self.t_offset_us
        rel_end = t_end_us - self.t_offset_us
        lo = int(self._ms_to_idx[rel_start // 1000])
        hi = int(self._ms_to_idx[-(-rel_end // 1000)])  # ceil division
        t = self._read("events/t", lo, hi).astype(np.int64)
        if t.size > 1 and np.any(t[1:] < t[:-1]):
            raise DataError(self.path, f"events/t is not sorted in index range [{lo}, {hi})")
        a = int(np.searchsorted(t, rel_start, side="left"))
        b = int(np.searchsorted(t, rel_end, side="left"))
        return lo + a, lo + b, t[a:b]

    def index_range(self, t_start_us: int, t_end_us: int) -> tuple[int, int]:
        """Exact event index range [i0, i1) of the window; raises WindowError outside the file."""
        i0, i1, _ = self._slice_t(int(t_start_us), int(t_end_us))
        return i0, i1

    def get_events(self, t_start_us: int, t_end_us: int) -> Events:
        """Events with t_start_us <= t < t_end_us (absolute us, t_offset included).

        Returns x, y (uint16, raw sensor grid), t (int64 absolute us), p (int8, {-1, +1}).
        Raises WindowError when the file cannot guarantee the whole window.
        """
        t_start_us, t_end_us = int(t_start_us), int(t_end_us)
        i0, i1, t_rel = self._slice_t(t_start_us, t_end_us)
        t = t_rel + self.t_offset_us
        events = Events(
            x=self._read("events/x", i0, i1).astype(np.uint16, copy=False),
            y=self._read("events/y", i0, i1).astype(np.uint16, copy=False),
            t=t,
            p=polarity_to_sign(self._read("events/p", i0, i1)),
        )
        assert t.size == 0 or (t[0] >= t_start_us and t[-1] < t_end_us)
        return events
