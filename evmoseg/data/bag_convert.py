"""Convert the ROS bags of one recording into a DSEC-layout sequence.

`convert_bags` writes, in a staging folder renamed onto OUT once complete:

    events/left/events.h5        the events topic, DSEC layout (evmoseg/data/dsec/writer.py)
    events/left/rectify_map.h5   raw -> camRect0 forward map from the camera info
    calibration/cam_to_cam.yaml  from the camera info (evmoseg/data/camera_info.py)
    calibration/cam_to_lidar.yaml  with a LiDAR topic, when /tf_static links its frame to the
                                 camera info's (the camera's optical frame)
    lidar_imu.bag                ROS1, /velodyne_points and /imu/data (with LiDAR / IMU topics)
    conversion.json              the source bags and topics and what was converted

Clock: the first event's ROS time fixes one StampConverter for every topic: UNIX epoch stamps
become microseconds since the UTC midnight before it (the DSEC clock), smaller stamps are kept
as they are. events.h5 gets t_offset = the first event; lidar_imu.bag is stamped in the same
clock (as time of day), which `data.lidar.stamp_clock: auto` reads back (a recording that crosses
midnight needs `time_of_day`).

Checks, each failing with one DataError naming the bag: the topics exist and carry a type this
module knows; header stamps of event packets, scans and IMU samples strictly increase (a repeat
usually means the topic is in the bags twice); event times never go back; events lie inside the
camera's resolution; the LiDAR overlaps the events.
"""

from __future__ import annotations

import contextlib
import json
import logging
from collections.abc import Iterator, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from evmoseg.data.camera_info import (
    CAMERA_INFO_TYPE,
    CameraModel,
    cam_to_cam,
    camera_model_from_message,
    rectify_map,
)
from evmoseg.data.dsec.sequence import BAG_NAME, EVENTS_FILE, RECTIFY_CANDIDATES
from evmoseg.data.dsec.writer import (
    EventsH5Writer,
    write_cam_to_lidar,
    write_rectify_map,
    write_yaml,
)
from evmoseg.data.lidar_bag import IMU_TYPE, POINTCLOUD2_TYPE, decode_pointcloud2
from evmoseg.data.lidar_types import ImuData, LidarScan, NonFiniteLog, StampConverter
from evmoseg.data.ros_bag import BagMessage, BagSet
from evmoseg.data.ros_events import EVENT_PACKET, EVENT_TYPES, EventBatch, EventStreamDecoder
from evmoseg.data.ros_events import stamp_ns as ros_stamp_ns
from evmoseg.data.ros_tf import lookup, static_transforms
from evmoseg.data.rosbag_writer import write_lidar_bag
from evmoseg.errors import ConfigError, DataError
from evmoseg.io import atomic_open
from evmoseg.staging import staged_directory

logger = logging.getLogger(__name__)

CONVERSION_FILE = "conversion.json"
FLUSH_EVENTS = 1 << 21  # events gathered before they are appended to events.h5
MAX_SPAN_US = 2**32  # events.h5 stores t - t_offset as uint32 microseconds (71.6 min)


@dataclass(frozen=True)
class ConvertResult:
    """What `convert_bags` wrote: the sequence folder and the facts of conversion.json."""

    path: str
    bags: list[str]
    events_topic: str
    event_type: str
    encoding: str | None
    camera_info_topic: str
    lidar_topic: str | None
    imu_topic: str | None
    stamp_clock: str
    day_start_ns: int
    t_offset_us: int
    time_range_us: list[int]
    num_events: int
    resolution: list[int]
    num_scans: int
    num_imu: int
    cam_to_lidar: bool


class _StampOrder:
    """Checks that a topic's header stamps strictly increase from message to message."""

    def __init__(self, topic: str):
        self.topic = topic
        self.last_ns: int | None = None

    def check(self, stamp_ns: int, message: BagMessage) -> None:
        last = self.last_ns
        if last is not None and stamp_ns <= last:
            what = "repeats" if stamp_ns == last else "goes back from"
            raise DataError(
                message.bag,
                f"topic {self.topic!r}: message {message.index} {what} the header stamp of the "
                f"message before ({stamp_ns / 1e9:.6f} s after {last / 1e9:.6f} s); stamps must "
                "increase (is the topic in the bags twice?)",
            )
        self.last_ns = stamp_ns


def _camera_info_topic(bagset: BagSet, topic: str | None) -> str:
    """`topic`, else the bags' only CameraInfo topic."""
    if topic is not None:
        bagset.require(topic, (CAMERA_INFO_TYPE,), "camera info")
        return topic
    found = bagset.topics_of_type(CAMERA_INFO_TYPE)
    if len(found) == 1:
        return found[0]
    if not found:
        raise DataError(
            bagset.name,
            "no sensor_msgs/CameraInfo topic: the event camera's intrinsics are needed "
            f"(the bag has: {bagset.describe_topics()})",
        )
    raise DataError(
        bagset.name,
        f"several CameraInfo topics ({', '.join(found)}): name the event camera's with "
        "--camera-info-topic",
    )


def _read_camera(bagset: BagSet, topic: str, events_topic: str) -> tuple[CameraModel, str]:
    """(camera, frame id) of the first CameraInfo message; a size of 0 is taken from the
    events."""
    message = bagset.first_message(topic)
    if message is None:
        raise DataError(bagset.topic(topic)[0].bag, f"no messages on camera info topic {topic!r}")
    msg = message.deserialize()
    fallback = None
    if int(msg.width) <= 0 or int(msg.height) <= 0:
        first = bagset.first_message(events_topic)
        if first is not None:
            events_msg = first.deserialize()
            fallback = (int(events_msg.width), int(events_msg.height))
    return camera_model_from_message(msg, message.bag, fallback), str(msg.header.frame_id)


class EventTopicWriter:
    """Checks decoded batches and streams them into events.h5, opened at the first event
    (`live`: readable while it grows, `EventsH5Writer(live=True)`)."""

    def __init__(
        self,
        path: Path,
        topic: str,
        resolution: tuple[int, int],
        stack: contextlib.ExitStack,
        live: bool = False,
    ):
        self.path = path
        self.live = live
        self.topic = topic
        self.resolution = resolution
        self.stack = stack
        self.writer: EventsH5Writer | None = None
        self.converter: StampConverter | None = None
        self.pending: list[tuple[np.ndarray, ...]] = []
        self.pending_count = 0
        self.last_t_ns: int | None = None
        self.first_us = 0
        self.last_us = 0
        self.count = 0

    def add(self, batch: EventBatch, message: BagMessage) -> None:
        if batch.size == 0:
            return
        where = f"topic {self.topic!r} message {message.index}"
        t_ns = batch.t_ns
        if np.any(t_ns[1:] < t_ns[:-1]):
            raise DataError(message.bag, f"{where}: its events are not in time order")
        if self.last_t_ns is not None and t_ns[0] < self.last_t_ns:
            raise DataError(
                message.bag,
                f"{where}: its first event ({t_ns[0] / 1e9:.6f} s) is before the last event of "
                f"the message before ({self.last_t_ns / 1e9:.6f} s); events must be sorted "
                "(is the topic in the bags twice?)",
            )
        width, height = self.resolution
        outside = (batch.x >= width) | (batch.y >= height)
        if outside.any():
            i = int(np.argmax(outside))
            raise DataError(
                message.bag,
                f"{where}: event at ({batch.x[i]}, {batch.y[i]}) lies outside the "
                f"{width}x{height} sensor of the camera info",
            )
        self.last_t_ns = int(t_ns[-1])
        if self.converter is None:
            self.converter = StampConverter.for_stream(int(t_ns[0]))
        t_us = np.asarray(self.converter.to_dataset_us(t_ns), np.int64)
        if self.writer is None:
            self.first_us = int(t_us[0])
            writer = EventsH5Writer(self.path, self.first_us, live=self.live)
            self.writer = self.stack.enter_context(writer)
        if t_us[-1] - self.first_us >= MAX_SPAN_US:
            raise DataError(
                message.bag,
                f"{where}: the events span more than {MAX_SPAN_US / 6e7:.1f} min, the uint32 "
                "microsecond range of events.h5; convert the recording in parts",
            )
        self.pending.append((batch.x, batch.y, t_us, batch.p))
        self.pending_count += batch.size
        self.last_us = int(t_us[-1])
        if self.pending_count >= FLUSH_EVENTS:
            self.flush()

    def flush(self) -> None:
        if self.pending:
            x, y, t_us, p = (np.concatenate(c) for c in zip(*self.pending, strict=True))
            self.writer.append(x, y, t_us, p)
            self.count += t_us.size
        self.pending, self.pending_count = [], 0

    def close(self, bag: Path) -> None:
        self.flush()
        if self.writer is None:
            raise DataError(bag, f"no events on topic {self.topic!r}")
        self.writer.close(self.last_us + 1)


class EventTopicDecoder:
    """Decodes one events topic message by message, checking what `convert` checks: one
    definition (md5 / hash) throughout, content that decodes, packet stamps that increase."""

    def __init__(self, topic: str, msgtype: str):
        self.topic, self.msgtype = topic, msgtype
        self.order = _StampOrder(topic)
        self.decoder: EventStreamDecoder | None = None
        self.digest: str | None = None

    def decode(self, message: BagMessage) -> EventBatch:
        """The events of `message`, the topic's next message."""
        if self.decoder is None:
            self.decoder = EventStreamDecoder(self.msgtype, message.connection.digest, message.ros1)
            self.digest = message.connection.digest
        elif message.connection.digest != self.digest:
            raise DataError(
                message.bag,
                f"topic {self.topic!r} is {self.msgtype} of another definition here than in the "
                "bag before (md5 / hash differ)",
            )
        try:
            header_ns, batch = self.decoder.decode(message.raw, message.deserialize)
        except ValueError as e:
            raise DataError(
                message.bag, f"topic {self.topic!r} message {message.index}: {e}"
            ) from e
        if self.msgtype == EVENT_PACKET:
            self.order.check(header_ns, message)  # the packets' time base
        return batch


def _write_events(
    bagset: BagSet,
    topic: str,
    msgtype: str,
    resolution: tuple[int, int],
    path: Path,
    progress: bool,
) -> tuple[EventTopicWriter, str | None]:
    """Decode, check and write the events topic into `path`; (writer state, packet encoding)."""
    events = EventTopicDecoder(topic, msgtype)
    total = sum(t.count for t in bagset.topic(topic))
    with contextlib.ExitStack() as stack:
        out = EventTopicWriter(path, topic, resolution, stack)
        stream = bagset.messages(topic)
        for message in tqdm(stream, total=total, desc="events", unit="msg", disable=not progress):
            out.add(events.decode(message), message)
        out.close(bagset.topic(topic)[0].bag)
    decoder = events.decoder
    if decoder is not None:
        decoder.report(f"{bagset.name}: {topic}")
    return out, None if decoder is None else decoder.encoding


def _dataset_us(converter: StampConverter, stamp_ns: int, message: BagMessage) -> int:
    t_us = int(converter.to_dataset_us(stamp_ns))
    if t_us < 0:
        raise DataError(
            message.bag,
            f"topic {message.topic!r} message {message.index} is stamped before the UTC day of "
            "the events",
        )
    return t_us


def _scans(
    bagset: BagSet, topic: str, converter: StampConverter, progress: bool
) -> Iterator[LidarScan]:
    """The LiDAR topic's scans in the events' clock, checked for increasing stamps."""
    order = _StampOrder(topic)
    drops = NonFiniteLog(bagset.name)
    total = sum(t.count for t in bagset.topic(topic))
    for message in tqdm(
        bagset.messages(topic), total=total, desc="LiDAR", unit="scan", disable=not progress
    ):
        msg = message.deserialize()
        stamp = ros_stamp_ns(msg.header.stamp)
        order.check(stamp, message)
        t_us = _dataset_us(converter, stamp, message)
        scan, n_dropped = decode_pointcloud2(msg, t_us, message.bag)
        drops.record(t_us, n_dropped)
        yield scan
    drops.summarise()


def _imu(bagset: BagSet, topic: str, converter: StampConverter) -> ImuData:
    """The IMU topic's samples in the events' clock, checked for increasing stamps."""
    order = _StampOrder(topic)
    t_us, rows = [], []
    for message in bagset.messages(topic):
        msg = message.deserialize()
        stamp = ros_stamp_ns(msg.header.stamp)
        order.check(stamp, message)
        t_us.append(_dataset_us(converter, stamp, message))
        w, a, q = msg.angular_velocity, msg.linear_acceleration, msg.orientation
        rows.append((w.x, w.y, w.z, a.x, a.y, a.z, q.x, q.y, q.z, q.w))
    values = np.asarray(rows, np.float64).reshape(-1, 10)
    return ImuData(np.asarray(t_us, np.int64), values[:, 0:3], values[:, 3:6], values[:, 6:10])


def _check_lidar_overlap(
    bagset: BagSet, topic: str, converter: StampConverter, events_us: tuple[int, int]
) -> None:
    """Fail before writing the LiDAR when its stamps miss the events' time range [start, end)."""
    span = bagset.span(topic)
    bag = bagset.topic(topic)[0].bag
    if span is None:
        raise DataError(bag, f"no messages on LiDAR topic {topic!r}")
    first, last = (int(converter.to_dataset_us(t)) for t in span.clock_range_ns)
    if first < events_us[1] and last >= events_us[0]:
        return
    raise DataError(
        bag,
        f"LiDAR topic {topic!r} spans [{first / 1e6:.6f}, {last / 1e6:.6f}] s, which does not "
        f"overlap the events' [{events_us[0] / 1e6:.6f}, {events_us[1] / 1e6:.6f}) s (events "
        f"start - LiDAR start = {(events_us[0] - first) / 1e6:.3f} s): are the two stamped by "
        "different clocks?",
    )


def _write_cam_to_lidar(bagset: BagSet, lidar_topic: str, camera_frame: str, path: Path) -> bool:
    """Write cam_to_lidar.yaml from /tf_static when it links the LiDAR and camera frames.

    T_lidar_camRect1 is the camera's optical frame in the LiDAR frame: cam_to_cam.yaml's
    camRect1 is cam0 (T_10 = I, R_rect1 = I), so the readers' chain gives T_lidar_camRect0 =
    T_lidar_cam0 R_rect0^T.
    """
    first = bagset.first_message(lidar_topic)
    lidar_frame = str(first.deserialize().header.frame_id) if first is not None else ""
    T_lidar_cam = None
    if lidar_frame and camera_frame and lidar_frame != camera_frame:
        # one frame id for both is a driver default, not a calibration
        T_lidar_cam = lookup(static_transforms(bagset), lidar_frame, camera_frame)
    if T_lidar_cam is None:
        logger.warning(
            "%s: no static transform links the LiDAR frame %r and the camera frame %r; the "
            "LiDAR applications need calibration/cam_to_lidar.yaml (T_lidar_camRect1: the "
            "camera's optical frame in the LiDAR frame)",
            bagset.name,
            lidar_frame,
            camera_frame,
        )
        return False
    write_cam_to_lidar(path, T_lidar_cam)
    return True


def convert_bags(
    bags: Sequence[str | Path],
    events_topic: str,
    out: str | Path,
    *,
    lidar_topic: str | None = None,
    imu_topic: str | None = None,
    camera_info_topic: str | None = None,
    overwrite: bool = False,
    progress: bool = True,
) -> ConvertResult:
    """Write the recording in `bags` as the DSEC-layout sequence folder `out` (see the module).

    camera_info_topic None: the bags' only sensor_msgs/CameraInfo topic. An IMU topic needs a
    LiDAR topic (lidar_imu.bag holds both). `out` must not exist unless `overwrite`.
    """
    if imu_topic is not None and lidar_topic is None:
        raise ConfigError("an IMU topic needs a LiDAR topic: lidar_imu.bag holds both")
    bagset = BagSet(bags)
    event_type = bagset.require(events_topic, EVENT_TYPES, "events")
    if lidar_topic is not None:
        bagset.require(lidar_topic, (POINTCLOUD2_TYPE,), "LiDAR")
    if imu_topic is not None:
        bagset.require(imu_topic, (IMU_TYPE,), "IMU")
    info_topic = _camera_info_topic(bagset, camera_info_topic)
    camera, camera_frame = _read_camera(bagset, info_topic, events_topic)
    out = Path(out)
    num_scans = num_imu = 0
    has_cam_to_lidar = False
    with staged_directory(out, overwrite=overwrite) as tmp:
        events, encoding = _write_events(
            bagset, events_topic, event_type, camera.resolution, tmp / EVENTS_FILE, progress
        )
        converter = events.converter
        time_range = (events.first_us, events.last_us + 1)
        write_yaml(tmp / "calibration" / "cam_to_cam.yaml", cam_to_cam(camera))
        write_rectify_map(tmp / RECTIFY_CANDIDATES[0], rectify_map(camera))
        if lidar_topic is not None:
            _check_lidar_overlap(bagset, lidar_topic, converter, time_range)
            imu = _imu(bagset, imu_topic, converter) if imu_topic is not None else None
            num_imu = 0 if imu is None else len(imu)
            scans = _scans(bagset, lidar_topic, converter, progress)
            num_scans = write_lidar_bag(tmp / BAG_NAME, scans, imu, stamp_clock="time_of_day")
            has_cam_to_lidar = _write_cam_to_lidar(
                bagset, lidar_topic, camera_frame, tmp / "calibration" / "cam_to_lidar.yaml"
            )
        result = ConvertResult(
            path=str(out),
            bags=[str(b.path) for b in bagset.bags],
            events_topic=events_topic,
            event_type=event_type,
            encoding=encoding,
            camera_info_topic=info_topic,
            lidar_topic=lidar_topic,
            imu_topic=imu_topic,
            stamp_clock=converter.mode,
            day_start_ns=converter.day_start_ns,
            t_offset_us=events.first_us,
            time_range_us=list(time_range),
            num_events=events.count,
            resolution=list(camera.resolution),
            num_scans=num_scans,
            num_imu=num_imu,
            cam_to_lidar=has_cam_to_lidar,
        )
        with atomic_open(tmp / CONVERSION_FILE) as f:
            json.dump(asdict(result), f, indent=2)
    logger.info(
        "wrote %s: %d events, %d scans, %d IMU samples", out, events.count, num_scans, num_imu
    )
    return result
