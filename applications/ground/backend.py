"""The ground-segmentation back-end interface and its factory (Patchwork++ or a RANSAC plane)."""

from __future__ import annotations

from typing import Protocol

import numpy as np

from applications.ground.config import SegmentationConfig


class GroundSegmenter(Protocol):
    """Labels the points of one (cropped) scan."""

    def segment(self, points_lidar: np.ndarray, intensity: np.ndarray | None) -> np.ndarray:
        """(N,) uint8 GroundLabel codes (ground, obstacle, out of range) for (N, 3) LiDAR-frame
        points in metres (z up) and their (N,) intensity or None."""
        ...


def build_segmenter(
    cfg: SegmentationConfig, sensor_height_m: float, has_intensity: bool
) -> GroundSegmenter:
    """The back-end cfg.backend names, for a LiDAR sensor_height_m above the ground."""
    if cfg.backend == "patchworkpp":
        from applications.ground.patchwork import PatchworkSegmenter

        return PatchworkSegmenter(cfg.patchwork, sensor_height_m, has_intensity)
    from applications.ground.ransac import RansacSegmenter

    return RansacSegmenter(cfg.ransac, sensor_height_m)
