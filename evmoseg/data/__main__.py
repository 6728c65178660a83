"""`python -m evmoseg.data info --seq S [--data-root R]`: what a sequence holds (`--bag B`: a ROS
bag); `convert --bag B --events-topic T --out R/S`: ROS bags as a DSEC-layout sequence;
`replay --seq S --out R`: S's events written into R/S as they were recorded, as a live file
that `python -m evmoseg.segment --stream` follows; `follow --bag B.bag.active --events-topic T
--out R/S`: the same from a ROS1 bag while it is recorded (docs/OUTPUTS.md#streaming)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from evmoseg.cli import (
    add_config_args,
    add_data_root_arg,
    add_debug_arg,
    load_command_config,
    main_entry,
)
from evmoseg.data.bag_cli import (
    add_convert_parser,
    add_follow_parser,
    run_bag_info,
    run_convert,
    run_follow,
)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of `python -m evmoseg.data`."""
    parser = argparse.ArgumentParser(prog="python -m evmoseg.data", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    info = sub.add_parser("info", help="print duration, events, calibration, LiDAR and GT found")
    add_data_root_arg(info)
    info.add_argument("--seq", help="sequence name, e.g. interlaken_00_a")
    info.add_argument("--bag", action="append", help="describe ROS bag(s) instead (repeatable)")
    add_config_args(info)
    add_convert_parser(sub)
    replay = sub.add_parser("replay", help="play a DSEC-layout sequence into a live events.h5")
    add_data_root_arg(replay)
    replay.add_argument("--seq", required=True, help="sequence name, e.g. interlaken_00_a")
    replay.add_argument("--out", required=True, help="data root to write the live OUT/SEQ into")
    replay.add_argument("--speed", type=float, default=1.0, help="x real time (default 1)")
    replay.add_argument("--chunk-ms", type=int, default=10, help="events per write (default 10)")
    add_debug_arg(replay)
    add_follow_parser(sub)
    return parser


def run_replay(args: argparse.Namespace) -> int:
    """Replay the sequence into OUT/<name>, say where."""
    from pathlib import Path

    from evmoseg.config import resolve_data_root
    from evmoseg.data import open_sequence
    from evmoseg.data.dsec.replay import replay_recording
    from evmoseg.data.dsec.sequence import DsecSequence
    from evmoseg.errors import ConfigError, DataError
    from evmoseg.io import check_output_dir

    if args.speed <= 0 or args.chunk_ms <= 0:
        raise ConfigError("--speed and --chunk-ms must be positive")
    seq = open_sequence(resolve_data_root(args.data_root), args.seq)
    if not isinstance(seq, DsecSequence):
        raise DataError(seq.path, "replay needs a sequence in the DSEC layout")
    dst = check_output_dir(Path(args.out)) / seq.name
    print(f"replaying {seq.path} into {dst} at {args.speed:g}x real time")
    replay_recording(seq.path, dst, args.speed, args.chunk_ms)
    print(f"wrote {dst}")
    return 0


def run(args: argparse.Namespace) -> int:
    """Convert bags, describe bags, or open the sequence and print what it holds."""
    if args.command == "convert":
        return run_convert(args)
    if args.command == "replay":
        return run_replay(args)
    if args.command == "follow":
        return run_follow(args)
    if args.bag:
        return run_bag_info(args)
    from evmoseg.config import resolve_data_root
    from evmoseg.data import open_sequence
    from evmoseg.data.config import InfoConfig
    from evmoseg.data.info import describe_sequence, format_info
    from evmoseg.errors import ConfigError

    if args.seq is None:
        raise ConfigError("info needs --seq S (or --bag B)")
    config = load_command_config(InfoConfig, args)
    root = resolve_data_root(args.data_root or config.data.root)
    seq = open_sequence(root, args.seq, config.data)
    print(format_info(describe_sequence(seq, config.data, config.slicer)))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `evmoseg-data` and `python -m evmoseg.data`."""
    return main_entry(build_parser, run, argv)


if __name__ == "__main__":
    sys.exit(main())
