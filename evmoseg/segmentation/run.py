"""Segment every window of a sequence with a checkpoint into its results folder, resuming."""

from __future__ import annotations

import csv
import logging
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from evmoseg.io import atomic_open, atomic_path
from evmoseg.segmentation.config import SegmentConfig
from evmoseg.segmentation.oracle import window_oracle
from evmoseg.segmentation.results import (
    finish,
    read_windows,
    start_or_resume,
    window_row,
    write_windows,
)

if TYPE_CHECKING:
    from evmoseg.data.ground_truth import GroundTruth
    from evmoseg.events.array import Events
    from evmoseg.pipeline import MotionSegmenter, PreparedWindow, WindowResult
    from evmoseg.viz.recording import Recording

log = logging.getLogger(__name__)


def segment_sequence(
    seq,
    checkpoint: Path,
    out: Path,
    cfg: SegmentConfig,
    progress=True,
    name: str | None = None,
    recording: Recording | None = None,
) -> Path:
    """Run the pipeline over every window of `seq` into OUT/<name>/segmentation (name: the one
    the sequence was opened by, e.g. `box/eval/seq_00`; default seq.name); returns that folder.
    With a `recording`, every window is logged to it (evmoseg.viz.recording): the ones kept
    from an earlier run from their saved outputs (unless the recording holds this folder).

    Finished windows are kept (their poses in windows.csv) when run.json names the same layout,
    checkpoint content and config (evmoseg.segmentation.results), the temporal memory is rebuilt
    from the windows before the first missing one. With cfg.prepare_ahead the next window is
    prepared while this one is finished (`evmoseg.lookahead`)."""
    from tqdm import tqdm

    from evmoseg.data.windows import sequence_windows
    from evmoseg.lookahead import lookahead, split_torch_threads

    windows = sequence_windows(seq, cfg.slicer)  # no events, too short: before any work
    seg_dir, gt, segmenter, rows = open_run(seq, checkpoint, out, cfg, name)
    window_oracle(seq, gt, *windows[0], segmenter, cfg, strict=True)  # fail before anything runs
    done = len(rows)
    if done:
        log.info("%s: resuming after %d of %d windows", seg_dir, done, len(windows))
    if recording is not None:
        from evmoseg.viz.recording import log_saved_segmentation

        if log_saved_segmentation(recording, seq, seg_dir, done) is None:
            recording = None  # this folder's windows are in the recording already
    rebuild_memory(seq, gt, windows[:done], segmenter, cfg)

    def prepare(k: int) -> tuple[Events, PreparedWindow]:
        t0, t1 = windows[k]
        events = seq.events(t0, t1)
        oracle = window_oracle(seq, gt, t0, t1, segmenter, cfg)
        return events, segmenter.prepare(events, t0, t1, oracle)

    with (
        split_torch_threads(cfg.prepare_ahead) as initializer,
        open(seg_dir / "windows.csv", "a", newline="") as f,
    ):
        prepared = lookahead(prepare, range(done, len(windows)), cfg.prepare_ahead, initializer)
        bar = tqdm(prepared, initial=done, total=len(windows), disable=not progress, desc=seq.name)
        writer = csv.writer(f)
        for k, (events, window) in enumerate(bar, start=done):
            res = segmenter.finish(window)
            prob = write_masks(seg_dir, k, res)
            if recording is not None:
                recording.window(
                    res.t1_us, events, seq.resolution, res.mask, prob, res.flow, res.depth
                )
            rows.append(write_window(seg_dir, k, res, cfg, writer))
            f.flush()
    finish(seg_dir, rows, seq.start_us, len(windows))
    return seg_dir


def open_run(
    seq, checkpoint: Path, out: Path, cfg: SegmentConfig, name: str | None
) -> tuple[Path, GroundTruth, MotionSegmenter, list[tuple[int, int, np.ndarray]]]:
    """Prepare OUT/<name>/segmentation for a run: (the folder, the sequence's ground truth, the
    segmenter, the windows.csv rows kept from an earlier run of the same checkpoint and
    config)."""
    from evmoseg.config import save_config
    from evmoseg.data.ground_truth import ground_truth
    from evmoseg.data.sequence import check_sequence_name
    from evmoseg.io import check_output_dir
    from evmoseg.pipeline import MotionSegmenter

    seg_dir = check_output_dir(out) / check_sequence_name(name or seq.name) / "segmentation"
    gt = ground_truth(seq)
    segmenter = MotionSegmenter.from_checkpoint(
        checkpoint,
        gt.K,
        seq.resolution,
        cfg.device,
        cfg.tam_memory,
        cfg.mask_threshold,
        cfg.pose_refinement,
    )
    for folder in ("masks", "probabilities"):
        (seg_dir / folder).mkdir(parents=True, exist_ok=True)
    (seg_dir / "done.json").unlink(missing_ok=True)
    start_or_resume(seg_dir, checkpoint, cfg)
    save_config(cfg, seg_dir / "config.yaml")
    rows = read_windows(seg_dir / "windows.csv")
    write_windows(seg_dir / "windows.csv", rows)  # drop a row cut by an interruption
    return seg_dir, gt, segmenter, rows


def rebuild_memory(seq, gt, done: list[tuple[int, int]], segmenter, cfg: SegmentConfig) -> None:
    """Step the segmenter through the last windows of `done` (already segmented), so the first
    new window finds the temporal memory it would have had."""
    for t0, t1 in done[max(0, len(done) - segmenter.cfg.tam_memory) :]:
        oracle = window_oracle(seq, gt, t0, t1, segmenter, cfg)
        segmenter.step(seq.events(t0, t1), t0, t1, oracle, refine_motion=False)


def write_masks(seg_dir: Path, k: int, res: WindowResult) -> np.ndarray:
    """Write masks/k.png and probabilities/k.png of one window (PNG: lossless, fast
    compression); returns the probabilities as written, (H, W) uint8."""
    import cv2

    png = [cv2.IMWRITE_PNG_COMPRESSION, 1]
    mask = np.where(res.mask, 255, 0).astype(np.uint8)
    with atomic_path(seg_dir / "masks" / f"{k:06d}.png") as tmp:
        cv2.imwrite(str(tmp), mask, png)
    prob = np.round(res.mask_prob * 255).astype(np.uint8)
    with atomic_path(seg_dir / "probabilities" / f"{k:06d}.png") as tmp:
        cv2.imwrite(str(tmp), prob, png)
    return prob


def write_window(
    seg_dir: Path, k: int, res: WindowResult, cfg: SegmentConfig, writer
) -> tuple[int, int, np.ndarray]:
    """Write window k's depth_flow file (on request) and windows.csv row; returns its
    (t0_us, t1_us, T_t0_t1)."""
    if cfg.save_depth_flow:
        with atomic_open(seg_dir / "depth_flow" / f"{k:06d}.npz", "wb") as g:
            outputs = {"depth": res.depth, "flow": res.flow, "T_t0_t1": res.T_t0_t1}
            present = {name: v for name, v in outputs.items() if v is not None}
            np.savez_compressed(g, t1_us=res.t1_us, **present)  # what the model predicts
    T = res.T_t0_t1 if res.T_t0_t1 is not None else np.eye(4)
    writer.writerow(window_row(res.t0_us, res.t1_us, T))
    return res.t0_us, res.t1_us, T
