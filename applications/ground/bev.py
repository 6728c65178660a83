"""Bird's-eye-view PNGs of a labelled scan: unfiltered and filtered side by side.

A panel shows x (forward) from 0 to range_m upwards and y (left) from +range_m/2 to -range_m/2
left to right, in the LiDAR frame, each point a 2x2 dot in its label's colour (green drivable,
purple obstacle, grey removed as dynamic, red out of range).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from applications.ground.labels import LABEL_COLOURS, ScanLabels
from evmoseg.io import atomic_path


def bev_panel(
    points_lidar: np.ndarray, labels: np.ndarray, range_m: float, px_per_m: float
) -> np.ndarray:
    """(S, S, 3) uint8 RGB panel, S = range_m * px_per_m; ground first so obstacles stay on
    top where both fall on one pixel."""
    size = int(round(range_m * px_per_m))
    panel = np.full((size, size, 3), 255, np.uint8)
    finite = np.isfinite(points_lidar).all(axis=1)
    row = np.floor((range_m - points_lidar[:, 0]) * px_per_m).astype(np.int64, copy=False)
    col = np.floor((range_m / 2 - points_lidar[:, 1]) * px_per_m).astype(np.int64, copy=False)
    inside = finite & (row >= 0) & (row < size - 1) & (col >= 0) & (col < size - 1)
    for code in (3, 0, 2, 1):  # draw order: out of range, ground, removed, obstacle
        sel = inside & (labels == code)
        for dr in (0, 1):
            for dc in (0, 1):
                panel[row[sel] + dr, col[sel] + dc] = LABEL_COLOURS[code]
    return panel


def _titled(panel: np.ndarray, title: str) -> np.ndarray:
    bar = np.full((24, panel.shape[1], 3), 255, np.uint8)
    cv2.putText(bar, title, (6, 17), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    return np.vstack([bar, panel])


def bev_image(
    points_lidar: np.ndarray, labels: ScanLabels, range_m: float, px_per_m: float, title: str
) -> np.ndarray:
    """(H, W, 3) uint8 RGB: the unfiltered and the filtered panel side by side."""
    left = _titled(bev_panel(points_lidar, labels.unfiltered, range_m, px_per_m), "unfiltered")
    right = _titled(
        bev_panel(points_lidar, labels.filtered, range_m, px_per_m), f"filtered ({title})"
    )
    gap = np.full((left.shape[0], 4, 3), 0, np.uint8)
    return np.hstack([left, gap, right])


def write_bev(path: Path, image_rgb: np.ndarray) -> None:
    """Write an RGB image as PNG, atomically."""
    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), cv2.cvtColor(image_rgb, cv2.COLOR_RGB2BGR)):
            raise OSError(f"could not write {tmp}")
