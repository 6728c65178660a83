"""Open ROS1 and ROS2 bags, one or several, and stream a topic's messages from them.

A ROS1 bag is a `.bag` file; a ROS2 bag is its folder (metadata.yaml with .db3 or .mcap files),
or one of those storage files. ROS1 bags embed their message definitions; ROS2 bags without them
are read with the ROS2 standard types plus the event messages (`ros_events.event_typestore`).
A topic may be split over several bags (a recording split by size): its messages are streamed
bag after bag, in the order of the bags' first message of it. Every rosbags error becomes a
DataError naming the bag.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rosbags.highlevel import AnyReader
from rosbags.interfaces import Connection
from rosbags.typesys.store import Typestore

from evmoseg.data.lidar_bag import BAG_ERRORS
from evmoseg.data.ros_events import event_typestore, stamp_ns
from evmoseg.errors import DataError

ROS2_STORAGE_SUFFIXES = (".db3", ".mcap")
SEARCH_WINDOW_NS = 1_000_000_000  # first window searched back from the end for a topic's last


def bag_location(path: str | Path) -> Path:
    """The path rosbags opens for `path`: a ROS1 `.bag` file or a ROS2 bag folder."""
    path = Path(path)
    if not path.exists():
        raise DataError(path, "bag not found")
    if path.is_file() and path.suffix == ".bag":
        return path
    if path.is_file() and path.suffix in ROS2_STORAGE_SUFFIXES:
        return path.parent if (path.parent / "metadata.yaml").is_file() else path
    if path.is_dir():
        if (path / "metadata.yaml").is_file():
            return path
        raise DataError(path, "a folder but not a ROS2 bag (no metadata.yaml)")
    raise DataError(path, "not a ROS bag (expected a ROS1 .bag file or a ROS2 bag folder)")


def is_ros1(path: Path) -> bool:
    """A ROS1 bag: `.bag`, or `.bag.active` while `rosbag record` writes it."""
    return path.suffix == ".bag" or path.name.endswith(".bag.active")


@contextlib.contextmanager
def open_bag(path: Path) -> Iterator[AnyReader]:
    """An open AnyReader on the bag at `path` (see bag_location); errors name the bag."""
    try:
        reader = AnyReader([path], default_typestore=event_typestore(ros1=is_ros1(path)))
        reader.open()
    except BAG_ERRORS as e:
        raise DataError(path, f"not a readable ROS bag ({type(e).__name__}: {e})") from e
    try:
        yield reader
    finally:
        reader.close()


@dataclass(frozen=True)
class TopicInfo:
    """One topic of one bag, from the bag's index (nothing deserialised)."""

    bag: Path
    topic: str
    msgtype: str
    count: int
    digest: str


@dataclass(frozen=True)
class BagInfo:
    """What the index of one bag holds: its span in record time and its topics."""

    path: Path
    ros1: bool
    start_ns: int
    end_ns: int
    topics: tuple[TopicInfo, ...]


@dataclass(frozen=True)
class BagMessage:
    """One message of a topic: its place in the stream, record time and serialised bytes."""

    bag: Path
    topic: str
    index: int  # position in the topic's stream over all bags
    record_ns: int
    raw: bytes
    connection: Connection
    typestore: Typestore  # the bag's types: deserialising works after the bag is closed

    @property
    def ros1(self) -> bool:
        return is_ros1(self.bag)

    def deserialize(self) -> Any:
        msgtype = self.connection.msgtype
        try:
            if self.ros1:
                return self.typestore.deserialize_ros1(self.raw, msgtype)
            return self.typestore.deserialize_cdr(self.raw, msgtype)
        except BAG_ERRORS as e:
            raise DataError(
                self.bag,
                f"topic {self.topic!r} message {self.index} cannot be deserialised as "
                f"{self.connection.msgtype} ({type(e).__name__}: {e})",
            ) from e


def same_topic(a: str, b: str) -> bool:
    return a.lstrip("/") == b.lstrip("/")


def _guarded(iterator: Iterator, path: Path) -> Iterator:
    """`iterator`'s items, its rosbags errors raised as DataError naming the bag."""
    while True:
        try:
            item = next(iterator, None)
        except BAG_ERRORS as e:
            raise DataError(path, f"corrupt message data ({type(e).__name__}: {e})") from e
        if item is None:
            return
        yield item


class BagSet:
    """The bags of one recording: their indexes, and streams of their topics' messages."""

    def __init__(self, paths: Sequence[str | Path]):
        if not paths:
            raise ValueError("BagSet needs at least one bag")
        locations = [bag_location(p) for p in paths]
        self.bags: list[BagInfo] = []
        for path in dict.fromkeys(locations):  # a bag named twice is read once
            with open_bag(path) as reader:
                topics = tuple(
                    TopicInfo(path, c.topic, c.msgtype, c.msgcount, c.digest)
                    for c in reader.connections
                )
                start, end = (reader.start_time, reader.end_time) if topics else (0, 0)
                self.bags.append(BagInfo(path, is_ros1(path), start, end, topics))
        self.bags.sort(key=lambda b: b.start_ns)
        self._topic_order: dict[str, list[BagInfo]] = {}

    @property
    def name(self) -> str:
        """The bags, for messages: one path, or all of them comma-separated."""
        return ", ".join(str(b.path) for b in self.bags)

    def all_topics(self) -> list[TopicInfo]:
        return [t for b in self.bags for t in b.topics]

    def describe_topics(self) -> str:
        topics = sorted({(t.topic, t.msgtype) for t in self.all_topics()})
        return ", ".join(f"{topic} ({msgtype})" for topic, msgtype in topics) or "none"

    def topic(self, topic: str) -> list[TopicInfo]:
        """Every bag's entry of `topic` (a leading '/' is optional), in bag order."""
        return [t for t in self.all_topics() if same_topic(t.topic, topic)]

    def require(self, topic: str, msgtypes: Sequence[str], role: str) -> str:
        """The message type of `topic`, which must exist and carry one of `msgtypes`."""
        found = self.topic(topic)
        if not found:
            raise DataError(
                self.name, f"no {role} topic {topic!r}; the bag has: {self.describe_topics()}"
            )
        types = sorted({t.msgtype for t in found})
        unknown = [t for t in types if t not in msgtypes]
        if unknown or len(types) > 1:
            raise DataError(
                found[0].bag,
                f"{role} topic {topic!r} carries {', '.join(types)}, a message type it does not "
                f"know for {role} (known: {', '.join(msgtypes)})",
            )
        return types[0]

    def topics_of_type(self, msgtype: str) -> list[str]:
        return sorted({t.topic for t in self.all_topics() if t.msgtype == msgtype})

    def topic_bags(self, topic: str) -> list[BagInfo]:
        """The bags holding `topic`, in the order of their first message of it."""
        if topic in self._topic_order:
            return self._topic_order[topic]
        bags = [b for b in self.bags if any(same_topic(t.topic, topic) for t in b.topics)]

        def first_record_ns(bag: BagInfo) -> int:
            with contextlib.closing(self._bag_messages(bag, topic)) as stream:
                first = next(stream, None)
            return bag.end_ns if first is None else first.record_ns

        if len(bags) > 1:
            bags.sort(key=first_record_ns)
        self._topic_order[topic] = bags
        return bags

    def messages(self, topic: str) -> Iterator[BagMessage]:
        """`topic`'s messages, bag after bag (see topic_bags), each bag in record order."""
        index = 0
        for bag in self.topic_bags(topic):
            for message in self._bag_messages(bag, topic, index):
                yield message
                index += 1

    def first_message(self, topic: str) -> BagMessage | None:
        """`topic`'s first message, None when it has none (the bag is closed again)."""
        with contextlib.closing(self.messages(topic)) as stream:
            return next(stream, None)

    def _bag_messages(
        self, bag: BagInfo, topic: str, index: int = 0, start_ns: int | None = None
    ) -> Iterator[BagMessage]:
        with open_bag(bag.path) as reader:
            connections = [c for c in reader.connections if same_topic(c.topic, topic)]
            stream = reader.messages(connections, start=start_ns)
            for i, (connection, record_ns, raw) in enumerate(_guarded(stream, bag.path)):
                yield BagMessage(
                    bag.path, topic, index + i, record_ns, raw, connection, reader.typestore
                )

    def span(self, topic: str) -> TopicSpan | None:
        """Record times and header stamps of `topic`'s first and last message (None when it has
        none), read without the stream in between: the last is searched for in growing windows
        before the end of the last bag holding the topic."""
        first = self.first_message(topic)
        if first is None:
            return None
        first_ns = (first.record_ns, _header_stamp_or_none(first))
        bag = self.topic_bags(topic)[-1]
        window = SEARCH_WINDOW_NS
        while True:
            start = max(bag.start_ns, bag.end_ns - window)
            last_ns = None
            with contextlib.closing(self._bag_messages(bag, topic, start_ns=start)) as stream:
                last = None
                for last in stream:  # noqa: B007  (the loop finds the last message)
                    pass
                if last is not None:
                    last_ns = (last.record_ns, _header_stamp_or_none(last))
            if last_ns is not None or start == bag.start_ns:
                last_ns = last_ns or first_ns
                return TopicSpan(first_ns[0], last_ns[0], first_ns[1], last_ns[1])
            window *= 8


@dataclass(frozen=True)
class TopicSpan:
    """Record times and header stamps (None: the type has no header) in ns of the first and
    last message of a topic."""

    first_record_ns: int
    last_record_ns: int
    first_stamp_ns: int | None
    last_stamp_ns: int | None

    @property
    def clock_range_ns(self) -> tuple[int, int]:
        """Header stamps when the messages have them, else record times; (earlier, later)."""
        if self.first_stamp_ns is not None and self.last_stamp_ns is not None:
            a, b = self.first_stamp_ns, self.last_stamp_ns
        else:
            a, b = self.first_record_ns, self.last_record_ns
        return min(a, b), max(a, b)


def _header_stamp_or_none(message: BagMessage) -> int | None:
    """The header stamp of a message in ns; None when it has none or cannot be deserialised."""
    try:
        msg = message.deserialize()
    except DataError:
        return None
    header = getattr(msg, "header", None)
    return None if header is None else stamp_ns(header.stamp)
