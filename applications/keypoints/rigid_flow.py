"""The image motion of the static scene predicted by the segmentation's depth and pose.

`python -m evmoseg.segment --set save_depth_flow=true` stores per window depth_flow/NNNNNN.npz
with `depth` (z-depth at the window end t1, metres, at the model resolution) and `T_t0_t1`
(maps points from the camera at t1 to the camera at t0). A static point at pixel p at t1 was at
p0 = pi(K T_t0_t1 D(p) K^-1 p) at t0, D read where p falls on the depth's grid; over a frame
interval dt its image moved by about (p - p0) dt / (t1 - t0). A track whose displacement
differs from that by far moves on its own.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from applications.keypoints.tracker import pixel_index
from applications.masks import index_not_after
from evmoseg.errors import DataError
from evmoseg.segmentation.results import read_windows


@dataclass(frozen=True)
class RigidMotion:
    """One window's prediction: depth (h, w) metres at its end at the model resolution,
    T_t0_t1 (4, 4), K (3, 3) of the sensor grid (W, H) = resolution, and scale = (frame
    interval) / (window length)."""

    depth: np.ndarray
    T_t0_t1: np.ndarray
    K: np.ndarray
    resolution: tuple[int, int]
    scale: float

    def displacement(self, xy: np.ndarray) -> np.ndarray:
        """(N, 2) predicted image motion over the frame interval of static points now at xy
        (N, 2) sensor pixels; NaN where the depth is unusable or the point was behind the
        camera."""
        h, w = self.depth.shape
        to_depth = np.array([w / self.resolution[0], h / self.resolution[1]])
        rows, cols = pixel_index((xy + 0.5) * to_depth - 0.5, (h, w))  # pixel centres scale
        d = self.depth[rows, cols].astype(np.float64)
        p = np.c_[xy, np.ones(len(xy))]
        X = (p @ np.linalg.inv(self.K).T) * d[:, None]
        X0 = X @ self.T_t0_t1[:3, :3].T + self.T_t0_t1[:3, 3]
        q = X0 @ self.K.T
        with np.errstate(divide="ignore", invalid="ignore"):
            p0 = q[:, :2] / q[:, 2:]
        bad = ~(np.isfinite(d) & (d > 0) & (q[:, 2] > 0))
        out = (xy - p0) * self.scale
        out[bad] = np.nan
        return out


class RigidFlowWindows:
    """The depth_flow/ files of a segmentation folder, served for frame times as `RigidMotion`.

    A frame at t uses the latest window ending at or before t, at most tolerance_us older (the
    windows of windows.csv, whose rows give each window's start and end).
    """

    def __init__(
        self, seg_dir: Path, K: np.ndarray, resolution: tuple[int, int], tolerance_us: int
    ):
        self.seg_dir = Path(seg_dir)
        windows = read_windows(self.seg_dir / "windows.csv")
        files = [self.seg_dir / "depth_flow" / f"{k:06d}.npz" for k in range(len(windows))]
        if not windows or not all(f.is_file() for f in files):
            raise DataError(self.seg_dir / "depth_flow", "no depth and pose of every window")
        self.times_us = np.array([t1 for _, t1, _ in windows], np.int64)
        self.window_us = np.array([t1 - t0 for t0, t1, _ in windows], np.int64)
        self.files = files
        self.K = np.asarray(K, np.float64)
        self.resolution = (int(resolution[0]), int(resolution[1]))
        self.tolerance_us = tolerance_us
        self._cache: tuple[int, np.ndarray, np.ndarray, int] | None = None

    @classmethod
    def find(
        cls, seg_dir: Path, K: np.ndarray, resolution: tuple[int, int], tolerance_us: int
    ) -> RigidFlowWindows | None:
        """The windows of seg_dir, or None when it holds no depth and pose."""
        try:
            return cls(seg_dir, K, resolution, tolerance_us)
        except (DataError, FileNotFoundError):
            return None

    def at(self, t_us: int, dt_us: int) -> RigidMotion | None:
        """The prediction for a frame at t_us, dt_us after the previous frame, or None."""
        i = index_not_after(self.times_us, t_us, self.tolerance_us)
        if i is None or dt_us <= 0:
            return None
        if self._cache is None or self._cache[0] != i:
            with np.load(self.files[i]) as z:
                if "depth" not in z or "T_t0_t1" not in z:
                    return None
                depth = np.asarray(z["depth"], np.float32).reshape(z["depth"].shape[-2:])
                T = np.asarray(z["T_t0_t1"], np.float64).reshape(4, 4)
            window_us = int(self.window_us[i])
            self._cache = (i, depth, T, window_us)
        _, depth, T, window_us = self._cache
        return RigidMotion(depth, T, self.K, self.resolution, dt_us / max(window_us, 1))
