"""`python -m applications.ground`: drivable-surface detection on motion-mask filtered LiDAR.

  python -m applications.ground [--data-root R --seq S --masks model|results|gt|none --out OUT]

Per scan: crop to the event camera's field of view, remove the points on moving objects with
the motion masks, segment the ground with Patchwork++ (or --set segmentation.backend=ransac),
with and without the filter. Without --seq it runs on the embedded default synthetic sequence
(generated on first use). Writes OUT/S/ground/{labels/, ply/, bev/, metrics.json, config.yaml};
`python -m evaluation.ground --results OUT` tabulates the metrics.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from applications.cli import build_app_parser, resolve_run
from evmoseg.cli import main_entry

DEFAULT_CONFIG = Path(__file__).resolve().parents[2] / "configs" / "ground.yaml"


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of `python -m applications.ground`."""
    return build_app_parser("python -m applications.ground", __doc__, DEFAULT_CONFIG)


def _fmt(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.3f}"


def main(args: argparse.Namespace) -> int:
    """Unpack the arguments, run the GroundPipeline and print what it found."""
    from applications.ground.config import GroundConfig
    from applications.ground.pipeline import GroundPipeline
    from evmoseg.data import open_sequence

    config, root, name = resolve_run(args, GroundConfig)
    seq = open_sequence(root, name, config.data)
    result = GroundPipeline(seq, config, Path(args.out), progress=not args.no_progress).run()
    print(
        f"{result.sequence}: {result.scans} scans, masks {result.masks.value} "
        f"({result.scans_without_mask} scans without one), {result.backend} "
        f"{result.scans_per_s:.0f} scans/s, sensor height {result.sensor_height_m:.2f} m"
    )
    if result.evaluation is None:
        print(result.skipped)
    else:
        ev = result.evaluation
        u, f = ev.unfiltered.scores(), ev.filtered.scores()
        print(
            f"ground IoU {_fmt(u['ground_iou'])} unfiltered -> {_fmt(f['ground_iou'])} filtered "
            f"(precision {_fmt(f['ground_precision'])}, recall {_fmt(f['ground_recall'])}); "
            f"dynamic removed {_fmt(ev.dynamic_removed_fraction)}, static lost "
            f"{_fmt(ev.static_lost_fraction)}; dynamic points in the obstacle map "
            f"{u['dynamic_as_obstacle']} -> {f['dynamic_as_obstacle']}"
        )
    print(f"wrote {result.out_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main_entry(build_parser, main))
