"""Scores of a ground run against the synthetic per-point labels (gt/lidar/NNNNNN.npz).

Inside the camera's field of view (the crop), for the unfiltered and the filtered labels:
ground precision / recall / IoU (predicted code 0 vs GT label 0; removed and out-of-range
points count as not ground) and the GT-dynamic points left as ground and as obstacle; for the
filter: the fraction of GT-dynamic points removed and of GT-static (ground or static) points
lost. Counts are summed over the scans of a sequence (pooled, not averaged per scan).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from applications.ground.labels import GroundLabel
from applications.lidar_labels import GtLidarLabels
from evmoseg.errors import DataError

GT_GROUND, GT_STATIC, GT_DYNAMIC = 0, 1, 2


@dataclass
class GroundCounts:
    """Pooled point counts of one labelling (unfiltered or filtered) inside the view."""

    tp: int = 0
    fp: int = 0
    fn: int = 0
    dynamic_as_ground: int = 0
    dynamic_as_obstacle: int = 0

    def add(self, pred: np.ndarray, gt: np.ndarray, in_view: np.ndarray) -> None:
        """Add one scan: pred (N,) GroundLabel codes, gt (N,) GT labels, in_view (N,) bool."""
        pred_ground = (pred == GroundLabel.GROUND) & in_view
        gt_ground = (gt == GT_GROUND) & in_view
        dynamic = (gt == GT_DYNAMIC) & in_view
        self.tp += int((pred_ground & gt_ground).sum())
        self.fp += int((pred_ground & ~gt_ground).sum())
        self.fn += int((~pred_ground & gt_ground).sum())
        self.dynamic_as_ground += int((dynamic & (pred == GroundLabel.GROUND)).sum())
        self.dynamic_as_obstacle += int((dynamic & (pred == GroundLabel.OBSTACLE)).sum())

    def scores(self) -> dict:
        """The metrics.json group: ground_precision/recall/iou (None when undefined) and the
        dynamic_as_ground / dynamic_as_obstacle counts."""

        def ratio(num: int, den: int) -> float | None:
            return num / den if den else None

        return {
            "ground_precision": ratio(self.tp, self.tp + self.fp),
            "ground_recall": ratio(self.tp, self.tp + self.fn),
            "ground_iou": ratio(self.tp, self.tp + self.fp + self.fn),
            "dynamic_as_ground": self.dynamic_as_ground,
            "dynamic_as_obstacle": self.dynamic_as_obstacle,
        }


@dataclass
class GroundEvaluation:
    """Pooled counts of a sequence: both labellings plus the filter's removal counts."""

    unfiltered: GroundCounts = field(default_factory=GroundCounts)
    filtered: GroundCounts = field(default_factory=GroundCounts)
    dynamic_in_view: int = 0
    dynamic_removed: int = 0
    static_in_view: int = 0
    static_lost: int = 0
    scans: int = 0

    def add(
        self, unfiltered: np.ndarray, filtered: np.ndarray, gt: np.ndarray, in_view: np.ndarray
    ) -> None:
        """Add one scan's labels (N,) uint8 codes, GT labels (N,) and crop (N,) bool."""
        if not (len(unfiltered) == len(filtered) == len(gt) == len(in_view)):
            raise ValueError(
                f"{len(gt)} GT labels for {len(unfiltered)}/{len(filtered)} labelled points"
            )
        self.unfiltered.add(unfiltered, gt, in_view)
        self.filtered.add(filtered, gt, in_view)
        removed = filtered == GroundLabel.REMOVED_DYNAMIC
        dynamic = (gt == GT_DYNAMIC) & in_view
        static = (gt != GT_DYNAMIC) & in_view
        self.dynamic_in_view += int(dynamic.sum())
        self.dynamic_removed += int((dynamic & removed).sum())
        self.static_in_view += int(static.sum())
        self.static_lost += int((static & removed).sum())
        self.scans += 1

    @property
    def dynamic_removed_fraction(self) -> float | None:
        return self.dynamic_removed / self.dynamic_in_view if self.dynamic_in_view else None

    @property
    def static_lost_fraction(self) -> float | None:
        return self.static_lost / self.static_in_view if self.static_in_view else None

    def to_json(self) -> dict:
        """The scores of metrics.json (without the run's identification) plus the raw counts."""
        return {
            "unfiltered": self.unfiltered.scores(),
            "filtered": self.filtered.scores(),
            "dynamic_removed_fraction": self.dynamic_removed_fraction,
            "static_lost_fraction": self.static_lost_fraction,
            "counts": {
                "unfiltered": asdict(self.unfiltered),
                "filtered": asdict(self.filtered),
                "dynamic_in_view": self.dynamic_in_view,
                "dynamic_removed": self.dynamic_removed,
                "static_in_view": self.static_in_view,
                "static_lost": self.static_lost,
            },
        }


def score_labels_dir(labels_dir: Path, gt: GtLidarLabels) -> GroundEvaluation:
    """Pooled scores of the labels/NNNNNN.npz files a ground run wrote, against the GT."""
    files = sorted(Path(labels_dir).glob("*.npz"))
    if not files:
        raise DataError(labels_dir, "no label files (run python -m applications.ground first)")
    evaluation = GroundEvaluation()
    for path in files:
        with np.load(path) as data:
            missing = {"unfiltered", "filtered", "in_view", "t_us"} - set(data.files)
            if missing:
                raise DataError(path, f"missing arrays {sorted(missing)}")
            unfiltered, filtered = data["unfiltered"], data["filtered"]
            in_view, t_us = data["in_view"], int(data["t_us"])
        evaluation.add(unfiltered, filtered, gt.labels(t_us, len(unfiltered)), in_view)
    return evaluation
