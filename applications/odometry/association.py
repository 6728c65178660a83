"""Frames and times: LiDAR poses into camRect0, SE(3) interpolation to window times, motions.

Frames: `T_a_b` maps points from b into a. A LiDAR odometry pose T_lidar0_lidar(t) becomes the
camRect0 pose T_cam0_cam(t) = T_camRect0_lidar T_lidar0_lidar(t) T_camRect0_lidar^-1 (the same
rigid motion seen from the camera, which is bolted to the LiDAR).
"""

from __future__ import annotations

import gtsam
import numpy as np


def to_pose3(T: np.ndarray) -> gtsam.Pose3:
    """gtsam Pose3 of a (4, 4) pose, its rotation orthonormalised (Rot3.ClosestTo): network
    and float32 rotations are not exactly orthonormal and Pose3(M) would keep the error."""
    T = np.asarray(T, np.float64)
    return gtsam.Pose3(gtsam.Rot3.ClosestTo(T[:3, :3]), T[:3, 3])


def lidar_to_camera(T_lidar0_lidar: np.ndarray, T_camRect0_lidar: np.ndarray) -> np.ndarray:
    """(N, 4, 4) camRect0 poses T_cam0_cam of LiDAR poses (N, 4, 4), T_camRect0_lidar (4, 4)."""
    T_cl = np.asarray(T_camRect0_lidar, np.float64)
    return T_cl @ np.asarray(T_lidar0_lidar, np.float64) @ np.linalg.inv(T_cl)


def relative_motions(T_world_sensor: np.ndarray) -> np.ndarray:
    """(N-1, 4, 4) motions T_i_(i+1) = inv(T_i) T_(i+1) between consecutive poses (N, 4, 4)."""
    T = np.asarray(T_world_sensor, np.float64)
    return np.linalg.inv(T[:-1]) @ T[1:]


def chain(T_rel: np.ndarray, T_first: np.ndarray | None = None) -> np.ndarray:
    """(N+1, 4, 4) poses from motions T_i_(i+1) (N, 4, 4), starting at T_first (identity)."""
    T = [np.eye(4) if T_first is None else np.asarray(T_first, np.float64)]
    for M in np.asarray(T_rel, np.float64):
        T.append(T[-1] @ M)
    return np.stack(T)


def interpolate_poses(
    t_us: np.ndarray,
    T_world_sensor: np.ndarray,
    t_query_us: np.ndarray,
    max_extrapolation_us: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Poses at the query times by SE(3) geodesic interpolation (gtsam Pose3.slerp).

    t_us: (N,) strictly increasing pose times; T_world_sensor: (N, 4, 4); t_query_us: (M,).
    Queries up to max_extrapolation_us outside [t_us[0], t_us[-1]] extrapolate the nearest
    motion; others, and queries next to a non-finite pose, are invalid (NaN poses).
    Returns (T (M, 4, 4), valid (M,) bool).
    """
    t_us = np.asarray(t_us, np.int64)
    T = np.asarray(T_world_sensor, np.float64)
    q = np.asarray(t_query_us, np.int64)
    out = np.full((len(q), 4, 4), np.nan)
    valid = np.zeros(len(q), bool)
    if len(t_us) == 0:
        return out, valid
    finite = np.isfinite(T).all(axis=(1, 2))
    if len(t_us) == 1:
        hit = np.abs(q - t_us[0]) <= max_extrapolation_us
        out[hit], valid[hit] = T[0], finite[0]
        return out, valid
    poses = [to_pose3(M) if ok else None for M, ok in zip(T, finite, strict=True)]
    inside = (q >= t_us[0] - max_extrapolation_us) & (q <= t_us[-1] + max_extrapolation_us)
    # segment [i, i+1] containing each query (the first / last one when extrapolating)
    seg = np.clip(np.searchsorted(t_us, q, side="right") - 1, 0, len(t_us) - 2)
    for k in np.flatnonzero(inside):
        i = int(seg[k])
        a, b = poses[i], poses[i + 1]
        if a is None or b is None:
            continue
        alpha = (q[k] - t_us[i]) / (t_us[i + 1] - t_us[i])
        out[k] = a.slerp(float(alpha), b).matrix()
        valid[k] = True
    return out, valid
