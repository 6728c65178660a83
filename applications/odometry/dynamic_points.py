"""Counts of the dynamic-point removal against the simulator's per-point LiDAR labels.

`gt/lidar/NNNNNN.npz` holds `labels` (uint8: 0 ground, 1 static, 2 dynamic) per point of scan N
of the bag, in the bag's point order, with the scan stamps in `gt/lidar/timestamps.txt`.
`DynamicPointCounts` accumulates, over all points and over the points in the camera's view, how
many dynamic points the filter removed and how many static (ground or static) points it lost.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from evmoseg.data.timestamps import read_timestamps_us

log = logging.getLogger(__name__)

DYNAMIC_LABEL = 2


class LidarLabels:
    """Per-point GT labels of the scans of a sequence (folder `gt/lidar`), looked up by stamp."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self.times_us = read_timestamps_us(self.folder / "timestamps.txt")

    @classmethod
    def find(cls, seq_dir: Path) -> LidarLabels | None:
        """The labels of the sequence in `seq_dir`, or None when it has none."""
        folder = Path(seq_dir) / "gt" / "lidar"
        return cls(folder) if (folder / "timestamps.txt").is_file() else None

    def for_scan(self, t_us: int, num_points: int) -> np.ndarray | None:
        """(N,) uint8 labels of the scan stamped t_us with num_points points, or None (no
        labels for that stamp, or a different point count: logged)."""
        i = int(np.searchsorted(self.times_us, t_us))
        if i >= len(self.times_us) or self.times_us[i] != t_us:
            return None
        path = self.folder / f"{i:06d}.npz"
        if not path.is_file():
            return None
        with np.load(path) as data:
            labels = np.asarray(data["labels"])
        if len(labels) != num_points:
            log.warning(
                "%s: %d labels for %d points, scan not scored", path, len(labels), num_points
            )
            return None
        return labels


@dataclass
class DynamicPointCounts:
    """Accumulated counts; `add` one scan at a time, `to_json` for metrics.json."""

    dynamic: int = 0
    dynamic_removed: int = 0
    static: int = 0
    static_removed: int = 0
    dynamic_in_view: int = 0
    dynamic_in_view_removed: int = 0
    static_in_view: int = 0
    static_in_view_removed: int = 0
    scans: int = 0

    def add(self, labels: np.ndarray, removed: np.ndarray, in_view: np.ndarray) -> None:
        """Count one scan: labels (N,) uint8, removed (N,) bool, in_view (N,) bool."""
        dyn = labels == DYNAMIC_LABEL
        self.dynamic += int(dyn.sum())
        self.dynamic_removed += int((dyn & removed).sum())
        self.static += int((~dyn).sum())
        self.static_removed += int((~dyn & removed).sum())
        self.dynamic_in_view += int((dyn & in_view).sum())
        self.dynamic_in_view_removed += int((dyn & in_view & removed).sum())
        self.static_in_view += int((~dyn & in_view).sum())
        self.static_in_view_removed += int((~dyn & in_view & removed).sum())
        self.scans += 1

    @staticmethod
    def _ratio(a: int, b: int) -> float | None:
        return a / b if b else None

    def to_json(self) -> dict:
        """removed_fraction (dynamic points removed / dynamic points) and static_lost_fraction
        (static points removed / static points) over all points of the scans, the same inside
        the camera's view, and the raw counts."""
        r = self._ratio
        return {
            "removed_fraction": r(self.dynamic_removed, self.dynamic),
            "static_lost_fraction": r(self.static_removed, self.static),
            "removed_fraction_in_view": r(self.dynamic_in_view_removed, self.dynamic_in_view),
            "static_lost_fraction_in_view": r(self.static_in_view_removed, self.static_in_view),
            "counts": {
                "dynamic": self.dynamic,
                "dynamic_removed": self.dynamic_removed,
                "static": self.static,
                "static_removed": self.static_removed,
                "dynamic_in_view": self.dynamic_in_view,
                "static_in_view": self.static_in_view,
                "scans": self.scans,
            },
        }
