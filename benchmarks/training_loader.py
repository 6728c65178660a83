"""Training input pipeline at DSEC's resolution: windows/s of one loader worker per stage.

Each stage of the paper recipe (`configs/train/paper`: 640x480 windows, crops of 512x384,
augmentation on) loads, from DSEC-format files, the event stacks of the window and its time
reversal (and the memory's stacks for the segmentation stage) and the ground truth its loss
reads. One `WindowDataset` in this process is one loader worker; a GPU that consumes G
samples/s needs about G / rate workers (docs/BENCHMARKS.md states G). Data: `--data-root R
--seq S` (any 640x480 DSEC-layout sequence), else a 1.2 s synthetic city drive at 640x480
written to a temporary folder (about 2 minutes on 2 cores).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from bench_sequence import sequence_or_generated

from evmoseg.config import load_config
from evmoseg.data.windows_dataset import WindowDataset
from evmoseg.paths import CONFIG_DIR
from evmoseg.train.config import TrainConfig
from evmoseg.train.stages import stage_ground_truth

STAGES = ("motion_compensation", "optical_flow", "segmentation")
SAMPLES = 30


def windows_per_s(ds: WindowDataset) -> float:
    ds[0]  # open the files
    step = max(1, len(ds) // SAMPLES)
    t0 = time.perf_counter()
    n = 0
    for epoch in range(2):  # two epochs: other crops and flips
        ds.set_epoch(epoch)
        for i in range(0, len(ds), step):
            ds[i]
            n += 1
    return n / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data-root", default="data")
    parser.add_argument("--seq", help="a 640x480 sequence of the data root (default: generated)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = sequence_or_generated(args.data_root, args.seq, Path(tmp), 1.2, (640, 480))
        print(f"{path.name}: one loader worker, paper recipe windows (640x480, crop 512x384)")
        for stage in STAGES:
            cfg = load_config(TrainConfig, CONFIG_DIR / "train" / "paper" / f"{stage}.yaml")
            windows = cfg.data.windows
            if stage == "segmentation" and cfg.model.tam:
                windows = windows.model_copy(update={"history": cfg.model.tam_memory})
            kinds = stage_ground_truth(stage, cfg.model)
            ds = WindowDataset([path], windows, cfg.seed, cfg.data.masks, kinds)
            rate = windows_per_s(ds)
            print(f"  {stage:19s} {rate:6.1f} windows/s per worker ({', '.join(sorted(kinds))})")


if __name__ == "__main__":
    main()
