"""Keypoint-tracking metrics with motion masks (the paper's "Acc." and "Recall", docs/METRICS.md).

- A track is *dynamic* when its position lies on the GT moving-object mask in strictly more than
  half of its GT-labelled frames. Labelled frames are the rows with a verified position (new,
  tracked, masked, blocked, shadow) that have a GT mask within the time tolerance; positions are
  rounded to the nearest pixel, as the tracker does when it applies a mask.
- A track is *filtered* when the motion mask removed it at some frame (masked) or prevented
  its creation (blocked); filtered points are followed as shadows while they stay on the mask
  (tracker.py), so a filtered track covers the frames the tracker would have followed it for.
- Recall = |filtered and dynamic| / |dynamic|; accuracy = |filtered and dynamic| / |filtered|.
  Tracks without any labelled frame are left out of both. Undefined ratios (0/0) are None.
- Also: kept features per frame, mean track length (frames kept, over tracks kept at least
  once), and kept features of dynamic tracks per frame; for the run with masks and the same
  tracker without masks.
- With the per-track decision (classifier.mode track) a track is filtered when the decision
  removed it (masked) or refused its detection (blocked), the same rule; the paper's per-frame
  filter on the same frames is scored beside it (`per_frame`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from applications.keypoints.tracker import FILTERED, KEPT, POSITIONED, on_mask
from applications.keypoints.tracklog import TrackLog
from evmoseg.data.timestamps import nearest_index
from evmoseg.errors import DataError

UNLABELLED = -1

PROTOCOL = {
    "dynamic": "on the GT moving mask in strictly more than half of the track's labelled frames",
    "labelled_frames": "rows new/tracked/masked/blocked/shadow with a GT mask within tolerance",
    "filtered": "removed by the motion mask at some frame (masked) or never created (blocked)",
    "recall": "|filtered and dynamic| / |dynamic|",
    "accuracy": "|filtered and dynamic| / |filtered|",
    "mean_track_length": "frames kept, mean over tracks kept in at least one frame",
    "per_frame": "rows kept (new or tracked) divided by the number of frames",
}


@dataclass(frozen=True)
class TrackMetrics:
    """Metrics of one tracking run (counts are tracks unless named per frame)."""

    frames: int
    tracks: int  # tracks with at least one labelled frame
    kept_tracks: int  # tracks that were a feature in at least one frame
    unlabelled_tracks: int
    dynamic: int
    filtered: int
    filtered_dynamic: int
    recall: float | None
    accuracy: float | None
    kept_per_frame: float
    dynamic_kept_per_frame: float
    mean_track_length: float | None


def _ratio(a: int, b: int) -> float | None:
    return a / b if b else None


def gt_labels(
    log: TrackLog, gt_masks, resolution: tuple[int, int], tolerance_us: int
) -> np.ndarray:
    """(N,) int8 per row of `log`: 1 on the GT moving mask, 0 off it, UNLABELLED (-1) where the
    position is unverified or no GT mask lies within tolerance_us of the frame.

    gt_masks: a MaskSequence (`timestamps_us`, `read(i).moving` (H, W) bool, `files`) whose
    masks must have the (W, H) `resolution` of the tracked frames.
    """
    return gt_labels_of([log], gt_masks, resolution, tolerance_us)[0]


def gt_labels_of(
    logs: Sequence[TrackLog], gt_masks, resolution: tuple[int, int], tolerance_us: int
) -> list[np.ndarray]:
    """`gt_labels` of several logs of the same frames, reading each GT mask once."""
    width, height = resolution
    t_us = np.concatenate([log.t_us for log in logs])
    xy = np.concatenate([log.xy for log in logs])
    labels = np.full(len(t_us), UNLABELLED, np.int8)
    positioned = np.flatnonzero(np.isin(np.concatenate([log.status for log in logs]), POSITIONED))
    times, groups = np.unique(t_us[positioned], return_inverse=True)
    for k, t in enumerate(times):
        i = nearest_index(gt_masks.timestamps_us, int(t), tolerance_us)
        if i is None:
            continue
        moving = gt_masks.read(i).moving
        if moving.shape != (height, width):
            raise DataError(
                gt_masks.files[i],
                f"GT mask is {moving.shape[1]}x{moving.shape[0]}, the frames are {width}x{height}",
            )
        rows = positioned[groups == k]
        labels[rows] = on_mask(xy[rows], moving)
    return np.split(labels, np.cumsum([len(log) for log in logs])[:-1])


def track_metrics(
    track_id: np.ndarray, status: np.ndarray, labels: np.ndarray, num_frames: int
) -> TrackMetrics:
    """Metrics of one run from its rows: track_id (N,), status (N,) TrackStatus codes, labels
    (N,) from `gt_labels`; num_frames: frames the run tracked (including frames without rows)."""
    if len(track_id) == 0:
        return TrackMetrics(num_frames, 0, 0, 0, 0, 0, 0, None, None, 0.0, 0.0, None)
    _, track = np.unique(track_id, return_inverse=True)  # (N,) track index of every row
    n_labelled = np.bincount(track, weights=labels != UNLABELLED)
    n_on = np.bincount(track, weights=labels == 1)
    kept = np.isin(status, KEPT)
    n_kept = np.bincount(track, weights=kept)
    labelled = n_labelled > 0
    dynamic = n_on * 2 > n_labelled
    filtered = (np.bincount(track, weights=np.isin(status, FILTERED)) > 0) & labelled
    hits = int(np.sum(filtered & dynamic))
    return TrackMetrics(
        frames=num_frames,
        tracks=int(labelled.sum()),
        kept_tracks=int(np.sum(n_kept > 0)),
        unlabelled_tracks=int((~labelled).sum()),
        dynamic=int(dynamic.sum()),
        filtered=int(filtered.sum()),
        filtered_dynamic=hits,
        recall=_ratio(hits, int(dynamic.sum())),
        accuracy=_ratio(hits, int(filtered.sum())),
        kept_per_frame=float(kept.sum() / max(num_frames, 1)),
        dynamic_kept_per_frame=float((kept & dynamic[track]).sum() / max(num_frames, 1)),
        mean_track_length=float(n_kept[n_kept > 0].mean()) if np.any(n_kept > 0) else None,
    )


def dynamic_track_ids(track_id: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """Sorted ids of the dynamic tracks (same rule as `track_metrics`); inputs (N,)."""
    ids, track = np.unique(track_id, return_inverse=True)
    n_labelled = np.bincount(track, weights=labels != UNLABELLED, minlength=len(ids))
    n_on = np.bincount(track, weights=labels == 1, minlength=len(ids))
    return ids[n_on * 2 > n_labelled]


@dataclass(frozen=True)
class TrackEvaluation:
    """One sequence: the run with motion masks and the same tracker without masks; with the
    per-track decision also the paper's per-frame filter (`per_frame`, else None).

    dynamic_ids: (K,) int64 ids of the dynamic tracks of the run with masks (for drawing).
    """

    sequence: str
    masks: str
    with_masks: TrackMetrics
    without_masks: TrackMetrics
    gt_tolerance_us: int
    dynamic_ids: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64), repr=False)
    per_frame: TrackMetrics | None = None

    @property
    def decision(self) -> str:
        """`track` for the per-track decision, `frame` for the paper's per-frame filter."""
        return "frame" if self.per_frame is None else "track"

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict (metrics.json), with the protocol."""
        out = {
            "sequence": self.sequence,
            "masks": self.masks,
            "decision": self.decision,
            "with_masks": asdict(self.with_masks),
            "without_masks": asdict(self.without_masks),
        }
        if self.per_frame is not None:
            out["per_frame"] = asdict(self.per_frame)
        out["protocol"] = {**PROTOCOL, "gt_tolerance_us": self.gt_tolerance_us}
        return out


def evaluate_logs(
    sequence: str,
    masks: str,
    masked: TrackLog,
    unmasked: TrackLog,
    gt_masks,
    resolution: tuple[int, int],
    num_frames: int,
    tolerance_us: int,
    per_frame: TrackLog | None = None,
) -> TrackEvaluation:
    """Score a run with masks (`masked`) and without (`unmasked`) against the GT masks, and
    the per-frame twin of a per-track run (`per_frame`) when given.

    masks: the source name of the masks used for `masked` ("none" when both logs are one run);
    gt_masks: a MaskSequence in the (W, H) `resolution` of the frames; num_frames: frames
    tracked; tolerance_us: largest time between a frame and its GT mask.
    """

    logs = [masked] + ([] if unmasked is masked else [unmasked])
    logs += [] if per_frame is None else [per_frame]
    labels = gt_labels_of(logs, gt_masks, resolution, tolerance_us)
    scores = [
        track_metrics(log.track_id, log.status, lab, num_frames)
        for log, lab in zip(logs, labels, strict=True)
    ]
    with_masks = scores[0]
    without_masks = with_masks if unmasked is masked else scores[1]
    dynamic = dynamic_track_ids(masked.track_id, labels[0])
    frame_metrics = None if per_frame is None else scores[-1]
    return TrackEvaluation(
        sequence, masks, with_masks, without_masks, tolerance_us, dynamic, frame_metrics
    )
