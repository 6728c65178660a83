"""Masked points that lie on the ground go back to the ground.

A motion mask also covers road next to and under a moving object (dilation, mask errors, the
LiDAR sweeping while the object moves), but a moving object stands on the ground, so a masked
point at the height of the ground segmented around it is ground, not object. The local ground
height is the median z of the nearest ground points in x-y (LiDAR frame, z up).
"""

from __future__ import annotations

import numpy as np


def masked_ground(
    points_lidar: np.ndarray,
    ground: np.ndarray,
    masked: np.ndarray,
    height_m: float,
    radius_m: float,
    neighbours: int = 5,
) -> np.ndarray:
    """(N,) bool: the `masked` points within height_m of the median z of their `neighbours`
    nearest `ground` points (x-y distance <= radius_m). points_lidar (N, 3) metres; ground and
    masked (N,) bool. Points without enough ground around them are never returned."""
    out = np.zeros(len(points_lidar), bool)
    ground_idx = np.flatnonzero(ground)
    masked_idx = np.flatnonzero(masked)
    if height_m <= 0 or len(ground_idx) < neighbours or len(masked_idx) == 0:
        return out
    from scipy.spatial import cKDTree  # here: commands that never restore ground skip scipy

    tree = cKDTree(points_lidar[ground_idx, :2])
    dist, nn = tree.query(points_lidar[masked_idx, :2], k=neighbours, distance_upper_bound=radius_m)
    enough = np.isfinite(dist).all(axis=1)  # missing neighbours have infinite distance
    z_ground = np.median(points_lidar[ground_idx[nn[enough]], 2], axis=1)
    near = np.abs(points_lidar[masked_idx[enough], 2] - z_ground) <= height_m
    out[masked_idx[enough][near]] = True
    return out
