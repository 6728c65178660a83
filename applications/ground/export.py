"""Per-scan outputs of the ground application: label npz files and coloured PLY clouds."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from applications.ground.labels import LABEL_COLOURS, ScanLabels
from evmoseg.io import atomic_open, atomic_path


def write_labels_npz(path: Path, labels: ScanLabels, in_view: np.ndarray, t_us: int) -> None:
    """labels/NNNNNN.npz: `unfiltered`, `filtered` (N,) uint8 GroundLabel codes in the bag's
    point order, `in_view` (N,) bool (the camera crop) and `t_us` (the scan stamp)."""
    with atomic_open(path, "wb") as f:
        np.savez_compressed(
            f,
            unfiltered=labels.unfiltered,
            filtered=labels.filtered,
            in_view=np.asarray(in_view, bool),
            t_us=np.int64(t_us),
        )


def read_labels_npz(path: Path) -> dict[str, np.ndarray]:
    """The arrays `write_labels_npz` wrote."""
    with np.load(path) as data:
        return {key: data[key] for key in data.files}


def write_ply(path: Path, points_lidar: np.ndarray, labels: np.ndarray) -> None:
    """A binary PLY of the finite (N, 3) LiDAR-frame points coloured by their (N,) codes."""
    import open3d as o3d

    finite = np.isfinite(points_lidar).all(axis=1)
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points_lidar[finite]))
    cloud.colors = o3d.utility.Vector3dVector(LABEL_COLOURS[labels[finite]] / 255.0)
    with atomic_path(path) as tmp:
        if not o3d.io.write_point_cloud(str(tmp), cloud, write_ascii=False):
            raise OSError(f"open3d could not write {tmp}")
