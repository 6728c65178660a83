"""Counts of the dynamic-point removal against the synthetic per-point LiDAR labels
(applications.lidar_labels): `DynamicPointCounts` accumulates, over all points and over the
points in the camera's view, how many dynamic points the filter removed and how many static
(ground or static) points it lost.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from applications.lidar_labels import DYNAMIC_LABEL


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
