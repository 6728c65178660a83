"""The synthetic sequences' per-point LiDAR ground truth, shared by odometry and ground.

`gt/lidar/NNNNNN.npz` holds `labels` (uint8: 0 ground, 1 static, 2 dynamic) per point of scan N
of the bag, in the bag's point order; `gt/lidar/timestamps.txt` has the scan stamps (us).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from evmoseg.data.timestamps import read_timestamps_us
from evmoseg.errors import DataError

GROUND_LABEL, STATIC_LABEL, DYNAMIC_LABEL = 0, 1, 2


class GtLidarLabels:
    """Per-point GT labels of a sequence's scans (folder `gt/lidar`), looked up by scan stamp."""

    def __init__(self, gt_dir: Path):
        self.gt_dir = Path(gt_dir)
        self.times_us = read_timestamps_us(self.gt_dir / "timestamps.txt")

    @classmethod
    def find(cls, seq_dir: Path) -> GtLidarLabels | None:
        """The labels of the sequence in `seq_dir`, or None when it has none (real data)."""
        folder = Path(seq_dir) / "gt" / "lidar"
        return cls(folder) if (folder / "timestamps.txt").is_file() else None

    def labels(self, t_us: int, num_points: int) -> np.ndarray:
        """(num_points,) uint8 GT labels of the scan stamped t_us; DataError when missing."""
        i = int(np.searchsorted(self.times_us, t_us))
        if i >= len(self.times_us) or self.times_us[i] != t_us:
            raise DataError(self.gt_dir / "timestamps.txt", f"no GT labels for the scan at {t_us}")
        path = self.gt_dir / f"{i:06d}.npz"
        if not path.is_file():
            raise DataError(path, "GT LiDAR labels not found")
        with np.load(path) as data:
            if "labels" not in data.files:
                raise DataError(path, "no `labels` array")
            labels = data["labels"]
        if labels.shape != (num_points,):
            raise DataError(path, f"{labels.shape} labels for a scan of {num_points} points")
        return labels
