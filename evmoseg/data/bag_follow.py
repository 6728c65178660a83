"""Follow a ROS1 bag while it is recorded, into a live DSEC-layout sequence.

The recorder's `NAME.bag.active` (or a finished `.bag`) is read chunk by chunk as it grows
(`ros1_tail`). The first CameraInfo message gives the calibration (cam_to_cam.yaml and the
rectify map, as `convert` writes them); the events topic then goes into a live events.h5
(`EventsH5Writer(live=True)`, published after every poll), with `convert`'s checks and clock.
`python -m evmoseg.segment --stream` follows that sequence while it grows: the two together
segment a recording as it is made. It ends when the recorder closes the bag (its index is
written) or when the file has not grown for `idle_s`; events that came before the camera
info wait for it. LiDAR and IMU topics are left to `convert` on the finished bag.
"""

from __future__ import annotations

import contextlib
import logging
import time
from dataclasses import dataclass
from pathlib import Path

from evmoseg.config import Config
from evmoseg.data.bag_convert import EventTopicDecoder, EventTopicWriter
from evmoseg.data.camera_info import (
    CAMERA_INFO_TYPE,
    cam_to_cam,
    camera_model_from_message,
    rectify_map,
)
from evmoseg.data.dsec.sequence import EVENTS_FILE, RECTIFY_CANDIDATES
from evmoseg.data.dsec.writer import write_rectify_map, write_yaml
from evmoseg.data.ros1_tail import Ros1Tail, TailMessage
from evmoseg.data.ros_bag import BagMessage, same_topic
from evmoseg.data.ros_events import EVENT_TYPES, event_typestore
from evmoseg.errors import DataError

log = logging.getLogger(__name__)


class FollowConfig(Config):
    """How `python -m evmoseg.data follow` waits for the bag and for it to grow."""

    wait_s: float = 60.0  # for the bag file to appear
    poll_ms: int = 20  # between reads of the growing file
    idle_s: float = 5.0  # unchanged this long: the recording counts as ended


@dataclass(frozen=True)
class FollowResult:
    """What `follow_bag` wrote: the sequence folder, its events and whether the recorder
    closed the bag (False: it stopped growing)."""

    path: Path
    num_events: int
    closed: bool


def follow_bag(
    bag: str | Path,
    events_topic: str,
    out: str | Path,
    camera_info_topic: str | None = None,
    cfg: FollowConfig | None = None,
) -> FollowResult:
    """Write the live sequence folder `out` from the ROS1 bag `bag` as it is recorded (see the
    module); camera_info_topic None: the first sensor_msgs/CameraInfo topic."""
    cfg = cfg or FollowConfig()
    bag, out = Path(bag), Path(out)
    if (out / EVENTS_FILE).exists():
        raise DataError(out / EVENTS_FILE, "exists: follow into a new folder")
    _wait_for(bag, cfg)
    with Ros1Tail(bag) as tail, contextlib.ExitStack() as stack:
        events = _EventsTopic(bag, out, events_topic, camera_info_topic, stack)
        last_growth = time.monotonic()
        while True:
            new = tail.poll()
            if new:
                last_growth = time.monotonic()
                events.add(new)
            if tail.finished or time.monotonic() - last_growth > cfg.idle_s:
                break
            time.sleep(cfg.poll_ms / 1000)
        count = events.close()
    if not tail.finished:
        log.warning("%s: not closed by its recorder, idle for %g s: ended", bag, cfg.idle_s)
    return FollowResult(out, count, tail.finished)


class _EventsTopic:
    """The events topic of a followed bag into `out`, once its camera info has come."""

    def __init__(
        self,
        bag: Path,
        out: Path,
        topic: str,
        camera_info_topic: str | None,
        stack: contextlib.ExitStack,
    ):
        self.bag, self.out, self.topic, self.stack = bag, out, topic, stack
        self.camera_info_topic = camera_info_topic
        self.typestore = event_typestore(ros1=True)
        self.counts: dict[str, int] = {}
        self.writer: EventTopicWriter | None = None
        self.decoder: EventTopicDecoder | None = None
        self.waiting: list[BagMessage] = []  # events before the camera info

    def add(self, messages: list[TailMessage]) -> None:
        """Take one poll's messages; write (and publish) the events they complete."""
        for m in map(self._message, messages):
            msgtype = m.connection.msgtype
            if self._wanted(m.topic, self.topic):
                if msgtype not in EVENT_TYPES:
                    raise DataError(self.bag, f"topic {m.topic!r} is {msgtype}, not events")
                self.waiting.append(m)
            elif self.writer is None and self._camera_info(m):
                self.writer = self._start(m)
        if self.writer is None:
            return
        for m in self.waiting:
            if self.decoder is None:
                self.decoder = EventTopicDecoder(self.topic, m.connection.msgtype)
            self.writer.add(self.decoder.decode(m), m)
        self.writer.flush()
        self.waiting = []

    def close(self) -> int:
        """Close events.h5 at the last event; the number of events written."""
        if self.writer is None:
            raise DataError(self.bag, "no sensor_msgs/CameraInfo message: no calibration")
        self.writer.close(self.bag)
        return self.writer.count

    def _message(self, m: TailMessage) -> BagMessage:
        topic = m.connection.topic
        index = self.counts.get(topic, 0)
        self.counts[topic] = index + 1
        return BagMessage(self.bag, topic, index, m.record_ns, m.raw, m.connection, self.typestore)

    def _camera_info(self, m: BagMessage) -> bool:
        wanted = self._wanted(m.topic, self.camera_info_topic)
        return m.connection.msgtype == CAMERA_INFO_TYPE and wanted

    @staticmethod
    def _wanted(topic: str, wanted: str | None) -> bool:
        return wanted is None or same_topic(topic, wanted)

    def _start(self, info: BagMessage) -> EventTopicWriter:
        """Write the calibration of CameraInfo message `info`; the live events writer."""
        camera = camera_model_from_message(info.deserialize(), info.bag)
        out = self.out
        for rel in ("calibration", Path(EVENTS_FILE).parent, Path(RECTIFY_CANDIDATES[0]).parent):
            (out / rel).mkdir(parents=True, exist_ok=True)
        write_yaml(out / "calibration" / "cam_to_cam.yaml", cam_to_cam(camera))
        write_rectify_map(out / RECTIFY_CANDIDATES[0], rectify_map(camera))
        log.info("%s: calibration from %s written, following %s", out, info.topic, self.topic)
        return EventTopicWriter(
            out / EVENTS_FILE, self.topic, camera.resolution, self.stack, live=True
        )


def _wait_for(bag: Path, cfg: FollowConfig) -> None:
    deadline = time.monotonic() + cfg.wait_s
    while not bag.is_file():
        if time.monotonic() > deadline:
            raise DataError(bag, f"no such bag after waiting {cfg.wait_s:g} s")
        time.sleep(cfg.poll_ms / 1000)
