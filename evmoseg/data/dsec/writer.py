"""Writers of the DSEC on-disk files, byte-compatible with what the readers (and DSEC tools) expect.

Used by the synthetic world and the example sequence; every file is written atomically.
"""

from __future__ import annotations

from pathlib import Path

import h5py
import hdf5plugin
import numpy as np
import yaml

from evmoseg.errors import DataError
from evmoseg.io import atomic_open, atomic_path

EVENT_CHUNK = 1 << 16  # events per h5 chunk: small enough that a 100 ms window reads little extra


def ms_to_idx(t_rel_us: np.ndarray, num_ms: int) -> np.ndarray:
    """`ms_to_idx[ms] = searchsorted(t, ms * 1000, side='left')` for ms in [0, num_ms)."""
    return np.searchsorted(t_rel_us, np.arange(num_ms, dtype=np.int64) * 1000, side="left")


class EventsH5Writer:
    """Streams time-sorted event chunks into a DSEC `events.h5` (Blosc zstd), building ms_to_idx
    as it goes, so a long recording never has to be held in memory.

    The file is written under a temporary name and renamed onto `path` only by a successful
    `close(end_us)`; leaving the context with an exception removes it. With `live`, it is
    written at `path` itself for readers that follow it as it grows (`EventSlicer(path,
    live=True)`, HDF5 single-writer / multiple-reader mode): ms_to_idx and t_offset exist from
    the start and every `append` publishes the milliseconds it completes. A live file that
    was never closed ends where its ms_to_idx ends, as any DSEC file.
    """

    def __init__(self, path: str | Path, t_offset_us: int, live: bool = False):
        self.path = Path(path)
        self.t_offset_us = int(t_offset_us)
        self.live = live
        if live:
            self._file = h5py.File(self.path, "w", libver="latest", track_order=False)
        else:
            self._atomic = atomic_path(self.path)
            self._tmp = self._atomic.__enter__()
            self._file = h5py.File(self._tmp, "w", track_order=False)
        compression = hdf5plugin.Blosc(cname="zstd", clevel=1, shuffle=hdf5plugin.Blosc.SHUFFLE)
        g = self._file.create_group("events")
        self._dsets = {
            name: g.create_dataset(
                name,
                shape=(0,),
                maxshape=(None,),
                dtype=dtype,
                chunks=(EVENT_CHUNK,),
                track_times=False,
                **compression,
            )
            for name, dtype in (
                ("x", np.uint16),
                ("y", np.uint16),
                ("t", np.uint32),
                ("p", np.uint8),
            )
        }
        self._ms_to_idx: list[np.ndarray] = []
        self._next_ms = 0  # first millisecond whose index is not known yet
        self._count = 0
        self._last_t = -1
        if live:
            self._live_index = self._file.create_dataset(
                "ms_to_idx", shape=(0,), maxshape=(None,), dtype=np.uint64, chunks=(4096,)
            )
            self._file.create_dataset("t_offset", data=np.int64(self.t_offset_us))
            self._file.swmr_mode = True

    @property
    def num_events(self) -> int:
        return self._count

    def append(
        self,
        x: np.ndarray,
        y: np.ndarray,
        t_us: np.ndarray,
        p: np.ndarray,
        complete_to_us: int | None = None,
    ) -> None:
        """Add events (t_us absolute, non-decreasing and not before earlier chunks).
        complete_to_us: no later event will come before it (a driver knows its clock), so the
        milliseconds up to it are final even where no event follows them yet."""
        t_rel = np.asarray(t_us, np.int64) - self.t_offset_us
        if t_rel.size and (t_rel[0] < max(self._last_t, 0) or np.any(np.diff(t_rel) < 0)):
            raise DataError(self.path, "events must be appended in time order after t_offset")
        if t_rel.size and t_rel[-1] >= 2**32:
            raise DataError(self.path, "recording longer than the uint32 microsecond range")
        # every millisecond boundary up to this chunk's last event (or the time it is
        # complete to) is now final
        last_ms = int(t_rel[-1]) // 1000 if t_rel.size else -1
        if complete_to_us is not None:
            complete_rel = int(complete_to_us) - self.t_offset_us
            if t_rel.size and complete_rel <= t_rel[-1]:
                raise DataError(self.path, "complete_to_us must lie after the chunk's events")
            last_ms = max(last_ms, complete_rel // 1000)
        if t_rel.size == 0 and last_ms < self._next_ms:
            return
        if last_ms >= self._next_ms:
            ms = np.arange(self._next_ms, last_ms + 1, dtype=np.int64)
            self._ms_to_idx.append(self._count + np.searchsorted(t_rel, ms * 1000, side="left"))
            self._next_ms = last_ms + 1
        n0, n1 = self._count, self._count + t_rel.size
        if t_rel.size:
            for name, arr in (("x", x), ("y", y), ("t", t_rel), ("p", np.asarray(p) > 0)):
                ds = self._dsets[name]
                ds.resize((n1,))
                ds[n0:n1] = np.asarray(arr).astype(ds.dtype)
            self._last_t = int(t_rel[-1])
        self._count = n1
        if self.live:
            self._publish()

    def _publish(self) -> None:
        """Live: flush the events, then extend the file's ms_to_idx by the milliseconds known
        since the last call (so a reader never sees an index to events not yet written)."""
        for ds in self._dsets.values():
            ds.flush()
        if not self._ms_to_idx:
            return
        new = np.concatenate(self._ms_to_idx)
        self._ms_to_idx = []  # published: the file holds them
        n0 = self._live_index.shape[0]
        self._live_index.resize((n0 + len(new),))
        self._live_index[n0:] = new.astype(np.uint64)
        self._live_index.flush()

    def close(self, end_us: int) -> None:
        """Finish the file: ms_to_idx covers every millisecond up to `end_us`, then rename."""
        end_rel = int(end_us) - self.t_offset_us
        if end_rel <= self._last_t:
            raise DataError(self.path, "end_us must lie after the last event")
        num_ms = -(-end_rel // 1000) + 1
        if num_ms > self._next_ms:
            self._ms_to_idx.append(np.full(num_ms - self._next_ms, self._count, np.int64))
        if self.live:
            self._publish()
            self._file.close()
            return
        ms_to_idx = np.concatenate(self._ms_to_idx) if self._ms_to_idx else np.zeros(0, np.int64)
        self._file.create_dataset(
            "ms_to_idx", data=ms_to_idx[:num_ms].astype(np.uint64), track_times=False
        )
        self._file.create_dataset("t_offset", data=np.int64(self.t_offset_us), track_times=False)
        self._file.close()
        self._atomic.__exit__(None, None, None)

    def abort(self) -> None:
        """Drop the partial file (live: close it as far as it got)."""
        self._file.close()
        if self.live:
            return
        try:
            raise RuntimeError("aborted")
        except RuntimeError as e:
            self._atomic.__exit__(type(e), e, e.__traceback__)
        self._tmp.unlink(missing_ok=True)

    def __enter__(self) -> EventsH5Writer:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None:
            self.abort()


def write_events_h5(
    path: str | Path,
    x: np.ndarray,
    y: np.ndarray,
    t_us: np.ndarray,
    p: np.ndarray,
    t_offset_us: int,
    end_us: int | None = None,
) -> None:
    """Write a DSEC `events.h5` in one go: t_us absolute, p in {-1,+1} or {0,1}.

    ms_to_idx covers every millisecond up to `end_us` (default: just past the last event).
    """
    t_us = np.asarray(t_us, np.int64)
    if t_us.size and (t_us[0] < t_offset_us or np.any(np.diff(t_us) < 0)):
        raise DataError(path, "events must be sorted and not before t_offset")
    last = int(t_us[-1]) if t_us.size else int(t_offset_us)
    with EventsH5Writer(path, t_offset_us) as writer:
        writer.append(x, y, t_us, p)
        writer.close(last + 1 if end_us is None else end_us)


def write_rectify_map(path: str | Path, map_xy: np.ndarray) -> None:
    """Write `rectify_map.h5` with the forward map (H, W, 2) raw -> rectified."""
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        f.create_dataset("rectify_map", data=np.asarray(map_xy, np.float32))


def identity_rectify_map(width: int, height: int) -> np.ndarray:
    """(H, W, 2) map of a sensor that is already rectified (the synthetic cameras)."""
    xs, ys = np.meshgrid(np.arange(width, dtype=np.float32), np.arange(height, dtype=np.float32))
    return np.stack([xs, ys], axis=-1)


def _camera(K: np.ndarray, resolution: tuple[int, int], kind: str, side: str, rect: bool) -> dict:
    cam = {
        "camera_type": kind,
        "camera_location": side,
        "is_rectified": rect,
        "camera_model": "pinhole",
        "camera_matrix": [float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2])],
        "resolution": [int(resolution[0]), int(resolution[1])],
    }
    if not rect:
        cam["distortion_coeffs"] = [0.0, 0.0, 0.0, 0.0]
        cam["distortion_model"] = "radtan"
    return cam


def pinhole_rig_cam_to_cam(K: np.ndarray, resolution: tuple[int, int], baseline_m: float) -> dict:
    """cam_to_cam.yaml content for an ideal rig: all four cameras share K, resolution and
    orientation (camRect1 = camRect0 geometry), the right cameras sit `baseline_m` to the right.

    This is the synthetic world's calibration; real recordings always ship their own file.
    """
    eye = np.eye(4)
    T_right = np.eye(4)
    T_right[0, 3] = -baseline_m  # T_21: a point in cam1 seen from cam2, baseline to the right
    f, cx, cy = float(K[0, 0]), float(K[0, 2]), float(K[1, 2])
    Q = [
        [1.0, 0.0, 0.0, -cx],
        [0.0, 1.0, 0.0, -cy],
        [0.0, 0.0, 0.0, f],
        [0.0, 0.0, 1 / baseline_m, -0.0],
    ]
    intrinsics = {}
    for i, (kind, side) in enumerate(
        (("event", "left"), ("frame", "left"), ("frame", "right"), ("event", "right"))
    ):
        intrinsics[f"cam{i}"] = _camera(K, resolution, kind, side, rect=False)
        if i > 0:
            T = T_right if i == 2 else eye
            intrinsics[f"cam{i}"]["T_cn_cnm1"] = T.tolist()
        intrinsics[f"camRect{i}"] = _camera(K, resolution, kind, side, rect=True)
    extrinsics = {"T_10": eye.tolist(), "T_21": T_right.tolist(), "T_32": eye.tolist()}
    extrinsics.update({f"R_rect{i}": np.eye(3).tolist() for i in range(4)})
    return {
        "intrinsics": intrinsics,
        "extrinsics": extrinsics,
        "disparity_to_depth": {"cams_03": Q, "cams_12": Q},
    }


def write_yaml(path: str | Path, data: dict) -> None:
    with atomic_open(path) as f:
        yaml.safe_dump(data, f, sort_keys=False)


def write_cam_to_lidar(path: str | Path, T_lidar_camRect1: np.ndarray) -> None:
    write_yaml(path, {"T_lidar_camRect1": np.asarray(T_lidar_camRect1, float).tolist()})
