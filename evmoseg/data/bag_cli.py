"""The ROS bag commands of `python -m evmoseg.data`: `convert`, `follow` and `info --bag`."""

from __future__ import annotations

import argparse
import sys


def add_convert_parser(sub: argparse._SubParsersAction) -> None:
    """The `convert` subcommand: ROS bags -> a DSEC-layout sequence."""
    convert = sub.add_parser(
        "convert", help="write ROS bags (events, camera info, LiDAR, IMU) as a DSEC-layout sequence"
    )
    convert.add_argument(
        "--bag", action="append", required=True, help="ROS1 .bag or ROS2 bag folder (repeatable)"
    )
    convert.add_argument(
        "--events-topic", required=True, help="dvs / prophesee / EventPacket topic"
    )
    convert.add_argument("--lidar-topic", help="sensor_msgs/PointCloud2 topic -> lidar_imu.bag")
    convert.add_argument("--imu-topic", help="sensor_msgs/Imu topic -> lidar_imu.bag")
    convert.add_argument(
        "--camera-info-topic", help="sensor_msgs/CameraInfo topic (default: the only one)"
    )
    convert.add_argument("--out", required=True, help="sequence folder to write, DATA_ROOT/SEQ")
    convert.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    convert.add_argument("--debug", action="store_true", help="show tracebacks and debug logs")


def run_convert(args: argparse.Namespace) -> int:
    from evmoseg.data.bag_convert import convert_bags

    result = convert_bags(
        args.bag,
        args.events_topic,
        args.out,
        lidar_topic=args.lidar_topic,
        imu_topic=args.imu_topic,
        camera_info_topic=args.camera_info_topic,
        overwrite=args.overwrite,
        progress=sys.stderr.isatty(),
    )
    span_s = (result.time_range_us[1] - result.time_range_us[0]) / 1e6
    print(
        f"{result.path}: {result.num_events} events over {span_s:.3f} s, "
        f"{result.num_scans} LiDAR scans, {result.num_imu} IMU samples"
    )
    return 0


def add_follow_parser(sub: argparse._SubParsersAction) -> None:
    """The `follow` subcommand: a ROS1 bag being recorded -> a live DSEC-layout sequence."""
    from evmoseg.cli import add_config_args

    follow = sub.add_parser(
        "follow",
        help="follow a ROS1 bag while it is recorded (NAME.bag.active) into a live sequence "
        "that `segment --stream` reads",
    )
    follow.add_argument("--bag", required=True, help="the ROS1 bag being recorded")
    follow.add_argument("--events-topic", required=True, help="dvs / EventPacket topic")
    follow.add_argument(
        "--camera-info-topic", help="sensor_msgs/CameraInfo topic (default: the first one)"
    )
    follow.add_argument("--out", required=True, help="sequence folder to write, DATA_ROOT/SEQ")
    add_config_args(follow)


def run_follow(args: argparse.Namespace) -> int:
    from evmoseg.cli import load_command_config
    from evmoseg.data.bag_follow import FollowConfig, follow_bag

    cfg = load_command_config(FollowConfig, args)
    result = follow_bag(args.bag, args.events_topic, args.out, args.camera_info_topic, cfg)
    how = "closed by its recorder" if result.closed else f"idle for {cfg.idle_s:g} s"
    print(f"wrote {result.path}: {result.num_events} events; the bag was {how}")
    return 0


def run_bag_info(args: argparse.Namespace) -> int:
    from evmoseg.data.bag_info import describe_bags
    from evmoseg.data.info import format_info

    print(format_info(describe_bags(args.bag)))
    return 0
