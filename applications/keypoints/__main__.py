"""`python -m applications.keypoints`: KLT keypoint tracking that keeps features off moving objects.

  python -m applications.keypoints [--data-root R --seq S --masks model|results|gt|none --out OUT]

Without --seq it runs on the embedded default synthetic sequence (generated on first use). The
masks default to the model's when the checkpoint exists, else the GT masks. Writes
OUT/S/keypoints/{tracks.csv, tracks_unmasked.csv, metrics.json, overlay.png, run.json,
config.yaml}; `python -m evaluation.tracks` builds the paper-style table from them.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from applications.cli import build_app_parser, resolve_run
from evmoseg.cli import main_entry

DEFAULT_CONFIG = Path(__file__).resolve().parents[2] / "configs" / "keypoints.yaml"


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of `python -m applications.keypoints`."""
    return build_app_parser("python -m applications.keypoints", __doc__, DEFAULT_CONFIG)


def _fmt(value: float | None, digits: int = 3) -> str:
    return "n/a" if value is None else f"{value:.{digits}f}"


def main(args: argparse.Namespace) -> int:
    """Unpack the arguments, run the KeypointPipeline and print what it found."""
    from applications.keypoints.config import KeypointsConfig
    from applications.keypoints.pipeline import KeypointPipeline
    from evmoseg.data import open_sequence

    config, root, name = resolve_run(args, KeypointsConfig)
    seq = open_sequence(root, name, config.data)
    result = KeypointPipeline(seq, config, Path(args.out), progress=not args.no_progress).run()
    print(
        f"{result.sequence}: {result.frames} frames, masks {result.masks.value} "
        f"({result.frames_without_mask} frames without one), tracker "
        f"{result.tracker_frames_per_s:.0f} frames/s"
    )
    if result.evaluation is None:
        print(result.skipped)
    else:
        w, wo = result.evaluation.with_masks, result.evaluation.without_masks
        print(
            f"accuracy {_fmt(w.accuracy)}, recall {_fmt(w.recall)} "
            f"({w.filtered_dynamic} of {w.dynamic} dynamic tracks filtered, {w.filtered} "
            f"filtered); dynamic features per frame {wo.dynamic_kept_per_frame:.2f} without "
            f"masks -> {w.dynamic_kept_per_frame:.2f} with; features per frame "
            f"{wo.kept_per_frame:.1f} -> {w.kept_per_frame:.1f}"
        )
    print(f"wrote {result.out_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main_entry(build_parser, main))
