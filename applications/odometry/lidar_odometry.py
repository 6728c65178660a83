"""KISS-ICP LiDAR odometry through its Python API, one scan at a time.

`LidarOdometry.register(points, t_point_us, t_us)` returns T_lidar0_lidar, the pose of the LiDAR
at the scan time in the frame of the first registered scan. With deskew, KISS-ICP moves every
point to the time of the scan's LATEST point (normalised time 1), so the pose belongs to
max(t_point_us); without per-point times it belongs to the scan stamp (+ stamp_offset_us).

Guards around the C++ code, which aborts the whole process (SIGABRT, uncatchable in Python) when
all per-point timestamps are equal: such a scan, and a scan without times, is registered with an
empty timestamp array (no deskew). Non-finite points are dropped, and a scan with fewer than
min_points points is not registered at all (the caller flags it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from applications.odometry.config import KissIcpConfig


@dataclass(frozen=True)
class LidarTrajectory:
    """KISS-ICP poses: t_us (N,) int64 pose times, T_lidar0_lidar (N, 4, 4), and the stamps of
    the scans that were skipped (too few points)."""

    t_us: np.ndarray
    T_lidar0_lidar: np.ndarray
    skipped_us: tuple[int, ...] = ()

    def __len__(self) -> int:
        return len(self.t_us)


def build_kiss_config(cfg: KissIcpConfig):
    """The KISSConfig of `cfg` (load_config(None) sets the defaults KISSConfig() leaves unset)."""
    from kiss_icp.config import load_config

    kiss = load_config(None)
    kiss.data.min_range = cfg.min_range_m
    kiss.data.max_range = cfg.max_range_m
    kiss.data.deskew = cfg.deskew
    kiss.mapping.voxel_size = cfg.voxel_size_m
    kiss.mapping.max_points_per_voxel = cfg.max_points_per_voxel
    kiss.adaptive_threshold.initial_threshold = cfg.initial_threshold_m
    kiss.adaptive_threshold.min_motion_th = cfg.min_motion_m
    kiss.registration.max_num_iterations = cfg.max_iterations
    kiss.registration.convergence_criterion = cfg.convergence
    kiss.registration.max_num_threads = cfg.max_threads
    return kiss


def deskew_times(t_point_us: np.ndarray | None, t_us: int) -> np.ndarray:
    """(N,) float64 seconds since the stamp for KISS-ICP's deskew, or an EMPTY array (no deskew)
    when there are no times or they are all equal (KISS-ICP would abort the process)."""
    if t_point_us is None or len(t_point_us) == 0 or np.ptp(t_point_us) <= 0:
        return np.zeros(0)
    return (np.asarray(t_point_us, np.int64) - int(t_us)) / 1e6


class LidarOdometry:
    """One KISS-ICP instance; `register` one scan at a time, `trajectory()` at the end."""

    def __init__(self, cfg: KissIcpConfig):
        from kiss_icp.kiss_icp import KissICP

        self.cfg = cfg
        self._kiss = KissICP(build_kiss_config(cfg))
        self._t_us: list[int] = []
        self._poses: list[np.ndarray] = []
        self._skipped: list[int] = []

    def register(
        self, points: np.ndarray, t_point_us: np.ndarray | None, t_us: int
    ) -> np.ndarray | None:
        """Register one scan: points (N, 3) metres in the LiDAR frame, t_point_us (N,) int64 or
        None, t_us the scan stamp. Returns T_lidar0_lidar (4, 4) at the pose time, or None when
        the scan was skipped (fewer than min_points finite points)."""
        points = np.asarray(points, np.float64).reshape(-1, 3)
        finite = np.isfinite(points).all(axis=1)
        if not finite.all():
            points = points[finite]
            t_point_us = None if t_point_us is None else np.asarray(t_point_us)[finite]
        if len(points) < self.cfg.min_points:
            self._skipped.append(int(t_us))
            return None
        times = deskew_times(t_point_us, t_us) if self.cfg.deskew else np.zeros(0)
        self._kiss.register_frame(points, times)
        # deskewed scans belong to their latest point (KISS-ICP's normalised time 1)
        stamp_us = int(t_us) + self.cfg.stamp_offset_us
        pose_t_us = int(np.max(t_point_us)) if len(times) else stamp_us
        if self._t_us and pose_t_us <= self._t_us[-1]:
            pose_t_us = self._t_us[-1] + 1  # keep pose times strictly increasing
        pose = np.array(self._kiss.last_pose, np.float64)
        self._t_us.append(pose_t_us)
        self._poses.append(pose)
        return pose

    def trajectory(self) -> LidarTrajectory:
        """The poses registered so far."""
        T = np.stack(self._poses) if self._poses else np.zeros((0, 4, 4))
        return LidarTrajectory(np.array(self._t_us, np.int64), T, tuple(self._skipped))
