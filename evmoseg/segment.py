"""`python -m evmoseg.segment --seq S [--data-root R --checkpoint C --out OUT]`: masks per window.

Runs the shipped checkpoint (or C) over every window of sequence S and writes
OUT/S/segmentation/: masks/ and probabilities/ (PNG per window, camRect0 resolution),
timestamps.txt (window ends, microseconds), odometry_events.txt (TUM: the pose net's window
motions chained in camRect0), depth_flow/ with --set save_depth_flow=true, config.yaml, run.json
and done.json (evmoseg.segmentation.results describes each file). The run resumes: finished
windows are kept when run.json names the same layout, checkpoint content and config (else it
starts over), and the folder counts as complete only once done.json exists. The library is
evmoseg.segmentation. --rerun FILE.rrd also logs every window (events, mask, probability,
flow, depth) to a rerun recording (docs/VIEWING.md). --stream follows a DSEC-layout sequence
whose events.h5 is still being recorded and writes each window as soon as its events are in,
until the file has not grown for stream.idle_s (docs/OUTPUTS.md#streaming).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from evmoseg.cli import (
    add_config_args,
    add_data_root_arg,
    add_rerun_args,
    load_command_config,
    main_entry,
    recording_target,
)
from evmoseg.errors import ConfigError
from evmoseg.paths import DEFAULT_CHECKPOINT


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of `python -m evmoseg.segment`."""
    parser = argparse.ArgumentParser(
        prog="python -m evmoseg.segment",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_data_root_arg(parser, config_key=None)
    parser.add_argument("--seq", required=True, help="sequence name, e.g. synth_city_test_00")
    parser.add_argument(
        "--checkpoint", default=str(DEFAULT_CHECKPOINT), help="default: the shipped checkpoint"
    )
    parser.add_argument("--out", default="out", help="output folder (default: out)")
    parser.add_argument("--no-progress", action="store_true")
    parser.add_argument(
        "--stream",
        action="store_true",
        help="follow a live events.h5 (HDF5 SWMR, DSEC layout) window by window",
    )
    add_rerun_args(parser)
    add_config_args(parser)
    return parser


def run(args: argparse.Namespace) -> int:
    """Load the config, open the sequence, segment it, say where."""
    from evmoseg.config import resolve_data_root
    from evmoseg.data import open_sequence
    from evmoseg.segmentation.config import SegmentConfig
    from evmoseg.segmentation.run import segment_sequence
    from evmoseg.viz.recording import open_recording

    cfg = load_command_config(SegmentConfig, args)
    if args.stream:
        import evmoseg.pipeline  # noqa: F401  (torch and the networks load before the recording)
        from evmoseg.segmentation.stream import open_live, segment_stream

        if args.rerun or args.rerun_spawn:
            raise ConfigError("--stream writes no rerun recording")
        seq = open_live(resolve_data_root(args.data_root), args.seq, cfg)
        print(f"wrote {segment_stream(seq, Path(args.checkpoint), Path(args.out), cfg, args.seq)}")
        return 0
    seq = open_sequence(resolve_data_root(args.data_root), args.seq)
    target = recording_target(args)
    with open_recording(target, seq.name, seq.start_us) as recording:
        seg_dir = segment_sequence(
            seq,
            Path(args.checkpoint),
            Path(args.out),
            cfg,
            not args.no_progress,
            args.seq,
            recording,
        )
    print(f"wrote {seg_dir}")
    if target.path is not None:
        print(f"wrote {target.path} (open it with: rerun {target.path})")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `evmoseg-segment` and `python -m evmoseg.segment`."""
    return main_entry(build_parser, run, argv)


if __name__ == "__main__":
    sys.exit(main())
