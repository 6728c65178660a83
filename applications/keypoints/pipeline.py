"""KeypointPipeline: mask-filtered KLT tracking of one sequence, with its outputs and metrics.

Writes OUT/S/keypoints/:
  tracks.csv           the run with motion masks (see applications.keypoints.tracklog), by
                       the decision `classifier.mode` names (frame: the paper's per-frame
                       filter; track: the per-track decision, motion.py)
  tracks_unmasked.csv  the same tracker without masks, in the same pass (absent for --masks none)
  tracks_per_frame.csv mode track: the paper's per-frame filter on the same frames and masks
  metrics.json         accuracy, recall and track statistics with and without masks (needs GT
                       masks; skipped with a message otherwise)
  overlay.png          kept / filtered / GT-dynamic features over frames spread over the sequence
  run.json             mask source used, frames, frames without a mask, tracker frames/s
  config.yaml          the resolved config (`masks.source: auto` replaced by the source used)
"""

from __future__ import annotations

import json
import logging
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from tqdm import tqdm

from applications.keypoints.config import KeypointsConfig
from applications.keypoints.frames import EventViewFrames
from applications.keypoints.metrics import TrackEvaluation, evaluate_logs
from applications.keypoints.overlay import write_overlay
from applications.keypoints.rigid_flow import RigidFlowWindows
from applications.keypoints.tracker import FrameCues, KltTracker
from applications.keypoints.tracklog import TrackLog, write_tracks_csv
from applications.masks import (
    MaskSource,
    MotionMasks,
    default_checkpoint,
    open_masks,
    resolve_source,
)
from applications.rerun_log import log_keypoint_frame
from evmoseg.config import save_config
from evmoseg.io import atomic_open
from evmoseg.lookahead import lookahead

if TYPE_CHECKING:
    from evmoseg.viz.recording import Recording

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class KeypointResult:
    """What a run did and where it wrote it.

    out_dir: OUT/S/keypoints; masks: the mask source used; frames: frames tracked;
    frames_without_mask: frames with no mask within the tolerance (tracked without one);
    tracker_frames_per_s: throughput of the masked tracker alone (no I/O, no segmentation);
    evaluation: the metrics, or None when the sequence has no GT masks (`skipped` says why).
    """

    out_dir: Path
    sequence: str
    masks: MaskSource
    frames: int
    frames_without_mask: int
    tracker_frames_per_s: float
    evaluation: TrackEvaluation | None
    skipped: str | None

    @property
    def tracks_csv(self) -> Path:
        """The tracks of the run with masks (OUT/S/keypoints/tracks.csv)."""
        return self.out_dir / "tracks.csv"


@dataclass(frozen=True)
class _Runs:
    """The logs of one pass (`unmasked is masked` for --masks none; per_frame: the paper's
    filter beside the per-track decision, else None) and the time of the tracker with masks."""

    masked: TrackLog
    unmasked: TrackLog
    per_frame: TrackLog | None
    frames_without_mask: int
    tracker_s: float


class KeypointPipeline:
    """Track features of `seq` (a DsecSequence) with motion masks; outputs go to OUT/S/keypoints.

    out: the output folder OUT (model masks are segmented into OUT/S/segmentation);
    recording: a rerun recording that gets every frame and its tracks (applications.rerun_log).
    """

    def __init__(
        self,
        seq,
        config: KeypointsConfig,
        out: Path,
        progress: bool = True,
        recording: Recording | None = None,
    ):
        self.seq = seq
        self.recording = recording
        self.config = config
        self.out = Path(out)
        self.out_dir = self.out / seq.name / "keypoints"
        self.progress = progress
        self.source = resolve_source(config.masks.source, default_checkpoint(config.masks))
        self._per_track_used = False

    def run(self) -> KeypointResult:
        """Track, write tracks, score against the GT (when present), draw the overlay."""
        frames = EventViewFrames(self.seq)
        masks = self._open_masks()
        runs = self._run_trackers(frames, masks)
        self._per_track_used = runs.per_frame is not None
        self._write_tracks(runs)
        evaluation, skipped = self._run_evaluation(frames, runs)
        self._write_overlay(frames, runs.masked, masks, evaluation)
        result = KeypointResult(
            out_dir=self.out_dir,
            sequence=self.seq.name,
            masks=self.source,
            frames=len(frames),
            frames_without_mask=runs.frames_without_mask,
            tracker_frames_per_s=len(frames) / runs.tracker_s if runs.tracker_s > 0 else 0.0,
            evaluation=evaluation,
            skipped=skipped,
        )
        self._write_summary(result, frames)
        return result

    # --- the steps ------------------------------------------------------------------------------
    def _open_masks(self) -> MotionMasks | None:
        return open_masks(self.config.masks, self.seq, self.out, self.progress, self.recording)[1]

    def _per_track(self, masks: MotionMasks | None) -> bool:
        return masks is not None and self.config.classifier.mode == "track"

    def _rigid_flow(self) -> RigidFlowWindows | None:
        """The depth and pose the segmentation saved (model and results masks), or None."""
        if self.source is MaskSource.MODEL:
            seg_dir = self.out / self.seq.name / "segmentation"
        elif self.source is MaskSource.RESULTS:
            seg_dir = Path(self.config.masks.results or self.out) / self.seq.name / "segmentation"
        else:
            return None
        if not (seg_dir / "depth_flow").is_dir():
            return None
        from evmoseg.data.ground_truth import ground_truth

        K = ground_truth(self.seq).K
        tolerance = self.config.masks.tolerance_us
        return RigidFlowWindows.find(seg_dir, K, self.seq.resolution, tolerance)

    def _run_trackers(self, frames: EventViewFrames, masks: MotionMasks | None) -> _Runs:
        """One pass over the frames: the tracker with masks and, when there are masks, a twin
        without them (the 'without masks' reference on exactly the same frames) and, with the
        per-track decision, a twin with the paper's per-frame filter; the twins run beside it,
        each in its own thread."""
        cfg = self.config
        per_track = self._per_track(masks)
        masked = KltTracker(cfg.tracker, cfg.classifier if per_track else None)
        unmasked = KltTracker(cfg.tracker) if masks is not None else None
        per_frame = KltTracker(cfg.tracker) if per_track else None
        rigid = self._rigid_flow() if per_track else None
        if per_track:
            log.info("per-track decision, rigid flow %s", "on" if rigid else "off")
        steps, twin_steps, frame_steps = [], [], []
        without_mask = 0
        tracker_s = 0.0

        def frame_inputs(i: int) -> tuple[int, np.ndarray, np.ndarray | None, np.ndarray | None]:
            t_us = int(frames.timestamps_us[i])
            moving = masks.at(t_us) if masks is not None else None
            probability = masks.probability_at(t_us) if per_track else None
            return t_us, frames.read(i), moving, probability

        # the next frame and its masks are read, and the twins track, in other threads (OpenCV
        # releases the GIL)
        inputs = lookahead(frame_inputs, range(len(frames)))
        bar = tqdm(inputs, total=len(frames), desc=self.seq.name, disable=not self.progress)
        with ThreadPoolExecutor(2, "evmoseg-twin") as pool:
            for i, (t_us, gray, moving, probability) in enumerate(bar):
                without_mask += masks is not None and moving is None
                twin = framed = None
                if unmasked is not None:
                    twin = pool.submit(unmasked.step, gray)
                if per_frame is not None:
                    framed = pool.submit(per_frame.step, gray, moving)
                cues = None
                if per_track:
                    dt_us = t_us - int(frames.timestamps_us[i - 1]) if i else 0
                    cues = FrameCues(probability, rigid.at(t_us, dt_us) if rigid else None)
                t0 = time.perf_counter()
                if per_track:
                    steps.append(masked.step(gray, cues=cues))
                else:
                    steps.append(masked.step(gray, moving))
                tracker_s += time.perf_counter() - t0
                if twin is not None:
                    twin_steps.append(twin.result())
                if framed is not None:
                    frame_steps.append(framed.result())
                if self.recording is not None:
                    log_keypoint_frame(self.recording, t_us, gray, steps[-1], moving)
        if without_mask:
            log.info("%d of %d frames had no mask within the tolerance", without_mask, len(frames))
        times = [int(t) for t in frames.timestamps_us]
        masked_log = TrackLog.from_steps(times, steps)
        unmasked_log = TrackLog.from_steps(times, twin_steps) if unmasked else masked_log
        frame_log = TrackLog.from_steps(times, frame_steps) if per_frame else None
        return _Runs(masked_log, unmasked_log, frame_log, int(without_mask), tracker_s)

    def _write_tracks(self, runs: _Runs) -> None:
        write_tracks_csv(self.out_dir / "tracks.csv", runs.masked)
        twin = self.out_dir / "tracks_unmasked.csv"
        if runs.unmasked is runs.masked:
            twin.unlink(missing_ok=True)  # a stale twin of an earlier masked run
        else:
            write_tracks_csv(twin, runs.unmasked)
        per_frame = self.out_dir / "tracks_per_frame.csv"
        if runs.per_frame is None:
            per_frame.unlink(missing_ok=True)
        else:
            write_tracks_csv(per_frame, runs.per_frame)

    def _gt(self):
        return getattr(self.seq, "masks", None)

    def _run_evaluation(
        self, frames: EventViewFrames, runs: _Runs
    ) -> tuple[TrackEvaluation | None, str | None]:
        metrics_path = self.out_dir / "metrics.json"
        gt = self._gt()
        if gt is None:
            where = getattr(self.seq, "masks_dir", self.seq.path)
            skipped = f"{self.seq.name}: no GT masks ({where}): metrics skipped, tracks written"
            log.warning("%s", skipped)
            metrics_path.unlink(missing_ok=True)
            return None, skipped
        evaluation = evaluate_logs(
            self.seq.name,
            self.source.value,
            runs.masked,
            runs.unmasked,
            gt,
            frames.resolution,
            len(frames),
            self.config.evaluation.gt_tolerance_us,
            runs.per_frame,
        )
        with atomic_open(metrics_path) as f:
            json.dump(evaluation.to_json(), f, indent=2)
        return evaluation, None

    def _write_overlay(
        self,
        frames: EventViewFrames,
        masked: TrackLog,
        masks: MotionMasks | None,
        evaluation: TrackEvaluation | None,
    ) -> None:
        cfg = self.config
        write_overlay(
            self.out_dir / "overlay.png",
            frames,
            masked,
            evaluation.dynamic_ids if evaluation else np.zeros(0, np.int64),
            masks,
            self._gt() if evaluation else None,
            cfg.overlay,
            cfg.evaluation.gt_tolerance_us,
            title=self.seq.name,
        )

    def _write_summary(self, result: KeypointResult, frames: EventViewFrames) -> None:
        masks_cfg = self.config.masks.model_copy(update={"source": self.source.value})
        save_config(
            self.config.model_copy(update={"masks": masks_cfg}), self.out_dir / "config.yaml"
        )
        with atomic_open(self.out_dir / "run.json") as f:
            json.dump(
                {
                    "sequence": result.sequence,
                    "masks": result.masks.value,
                    "decision": "track" if self._per_track_used else "frame",
                    "frames": result.frames,
                    "frames_without_mask": result.frames_without_mask,
                    "frames_warped_from_camRect1": frames.warped,
                    "tracker_frames_per_s": round(result.tracker_frames_per_s, 1),
                    "metrics_skipped": result.skipped,
                },
                f,
                indent=2,
            )
