"""Segment a recording while it is being written: each window as soon as its events are in.

The sequence is a DSEC-layout folder whose events.h5 a recorder is still writing in HDF5's
single-writer / multiple-reader mode (`EventsH5Writer(live=True)`; `python -m evmoseg.data
replay` plays a finished recording that way). Every poll reads how far the file's ms_to_idx
has grown; each window that ends inside it is segmented at once, and its masks,
probabilities, motion and windows.csv row are written as soon as it is finished, while the
next one is awaited and prepared (`evmoseg.lookahead`). The results folder is the
one `segment_sequence` writes, resumable the same way, and counts as complete (done.json) once
the recording has not grown for `stream.idle_s`.
"""

from __future__ import annotations

import csv
import itertools
import logging
import time
from pathlib import Path
from typing import TYPE_CHECKING

from evmoseg.errors import ConfigError, DataError
from evmoseg.lookahead import lookahead, split_torch_threads
from evmoseg.segmentation.config import SegmentConfig
from evmoseg.segmentation.results import finish
from evmoseg.segmentation.run import open_run, rebuild_memory, write_masks, write_window

if TYPE_CHECKING:
    from evmoseg.data.dsec.sequence import DsecSequence
    from evmoseg.pipeline import PreparedWindow

log = logging.getLogger(__name__)


def open_live(data_root: Path, name: str, cfg: SegmentConfig) -> DsecSequence:
    """The live DSEC sequence `name` under data_root, waiting up to stream.wait_s for its
    recorder to create it (calibration first, then the events file)."""
    from evmoseg.data import open_sequence

    deadline = time.monotonic() + cfg.stream.wait_s
    while True:
        try:
            return open_sequence(data_root, name, live=True)
        except DataError:
            if time.monotonic() > deadline:
                raise
            time.sleep(cfg.stream.poll_ms / 1000)


def segment_stream(
    seq: DsecSequence, checkpoint: Path, out: Path, cfg: SegmentConfig, name: str | None = None
) -> Path:
    """Follow `seq` (a DsecSequence opened with live=True) until it stops growing, segmenting
    every full window as it arrives; returns OUT/<name>/segmentation."""
    if cfg.oracle_motion or cfg.oracle_flow:
        raise ConfigError("--stream: oracle_motion and oracle_flow need a finished recording")
    seg_dir, gt, segmenter, rows = open_run(seq, checkpoint, out, cfg, name)
    length = cfg.slicer.window_ms * 1000
    stride = (cfg.slicer.stride_ms or cfg.slicer.window_ms) * 1000

    def window(k: int) -> tuple[int, int]:
        t0 = seq.start_us + k * stride
        return t0, t0 + length

    slicer = seq.slicer
    slicer.refresh()
    first = len(rows)
    rebuild_memory(seq, gt, [window(j) for j in range(first)], segmenter, cfg)
    if first:
        log.info("%s: resuming after %d windows", seg_dir, first)
    last_growth = time.monotonic()

    def arrive(k: int) -> PreparedWindow | None:
        """Window k prepared once its events are in; None once the recording is idle."""
        nonlocal last_growth
        t0, t1 = window(k)
        while t1 > slicer.end_us:
            if slicer.refresh():
                last_growth = time.monotonic()
            elif time.monotonic() - last_growth > cfg.stream.idle_s:
                return None
            else:
                time.sleep(cfg.stream.poll_ms / 1000)
        return segmenter.prepare(seq.events(t0, t1), t0, t1)

    k = first
    with (
        split_torch_threads(cfg.prepare_ahead) as initializer,
        open(seg_dir / "windows.csv", "a", newline="") as f,
    ):
        writer = csv.writer(f)
        windows = itertools.count(first)
        for prepared in lookahead(arrive, windows, cfg.prepare_ahead, initializer):
            if prepared is None:
                break
            res = segmenter.finish(prepared)
            write_masks(seg_dir, k, res)
            rows.append(write_window(seg_dir, k, res, cfg, writer))
            f.flush()
            k += 1
    if not rows:
        raise DataError(slicer.path, "the recording never held a full window")
    finish(seg_dir, rows, seq.start_us, k)
    log.info("%s: recording idle for %g s, %d windows", slicer.path, cfg.stream.idle_s, k)
    return seg_dir
