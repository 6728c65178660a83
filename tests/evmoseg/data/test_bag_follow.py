"""`follow`: a ROS1 bag read while it is recorded gives the events.h5 `convert` gives.

The recorder is imitated byte for byte: a finished bag (small chunks) is copied into
`NAME.bag.active` piece by piece with its bag header's index_pos at 0 until the end, as
`rosbag record` leaves it; a chunk whose data length is still 0 (the C++ recorder's placeholder
while it writes the chunk) is not read until the length is there.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from rosbags.rosbag1 import Writer as Writer1
from test_bag_convert import DAY_NS, DVS_EVENT_ARRAY, NOON_US, Bag, known_events, read_h5

from evmoseg.data.__main__ import main
from evmoseg.data.bag_convert import convert_bags
from evmoseg.data.bag_follow import FollowConfig, follow_bag
from evmoseg.data.ros1_tail import MAGIC, Ros1Tail
from evmoseg.errors import DataError

FAST = FollowConfig(wait_s=10, poll_ms=5, idle_s=1.5)


def write_small_chunks(bag: Bag, path: Path, compression=None) -> Path:
    """`bag` as a ROS1 bag of 4 kB chunks (many chunks, as a long recording has)."""
    writer = Writer1(path)
    if compression is not None:
        writer.set_compression(compression)
    with writer:
        writer.chunk_threshold = 4096
        conns = {}
        for topic, msgtype, record_ns, msg in sorted(bag.items, key=lambda i: i[2]):
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msgtype, typestore=bag.store)
            writer.write(conns[topic], record_ns, bag.store.serialize_ros1(msg, msgtype))
    return path


def dvs_bag() -> Bag:
    """dvs events over 1 s after their camera info."""
    x, y, p, _, t_ns = known_events()
    bag = Bag(ros1=True)
    bag.camera_info("/dvs/camera_info", DAY_NS + NOON_US * 1000 - 1000)
    bag.event_arrays("/dvs/events", DVS_EVENT_ARRAY, x, y, p, t_ns)
    return bag


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """A finished ROS1 bag of `dvs_bag` and its conversion."""
    root = tmp_path_factory.mktemp("follow")
    path = write_small_chunks(dvs_bag(), root / "robot.bag")
    result = convert_bags([path], "/dvs/events", root / "converted", progress=False)
    assert result.num_events == known_events()[3].size
    return path, root / "converted"


def index_pos_offset(data: bytes) -> int:
    """Where the bag header's 8-byte index_pos value lies in the file."""
    return data.index(b"index_pos=", len(MAGIC)) + len(b"index_pos=")


def recording_bytes(data: bytes) -> bytearray:
    """The file as the recorder leaves it before closing: index_pos still 0."""
    active = bytearray(data)
    at = index_pos_offset(data)
    active[at : at + 8] = bytes(8)
    return active


def record(src: Path, dst: Path, piece: int = 1500, pause_s: float = 0.002) -> None:
    """Write src's bytes into dst as a recorder would: growing piece by piece, the index and
    index_pos last."""
    data = src.read_bytes()
    active = recording_bytes(data)
    at = index_pos_offset(data)
    index_pos = int.from_bytes(data[at : at + 8], "little")
    with open(dst, "wb") as f:
        for i in range(0, index_pos, piece):
            f.write(active[i : min(i + piece, index_pos)])
            f.flush()
            time.sleep(pause_s)
        f.write(data[index_pos:])
        f.seek(at)
        f.write(data[at : at + 8])  # the recorder closes the bag: its index is there


def assert_same_sequence(a: Path, b: Path) -> None:
    ha, hb = read_h5(a), read_h5(b)
    for key in ("x", "y", "t", "p", "ms_to_idx"):
        np.testing.assert_array_equal(ha[key], hb[key])
    assert ha["t_offset"] == hb["t_offset"]
    cal = "calibration/cam_to_cam.yaml"
    assert yaml.safe_load((a / cal).read_text()) == yaml.safe_load((b / cal).read_text())


def test_a_recorded_bag_followed_equals_its_conversion(recording, tmp_path):
    src, converted = recording
    active = tmp_path / "robot.bag.active"
    writer = threading.Thread(target=record, args=(src, active))
    writer.start()  # the follower may start before the file exists: it waits
    result = follow_bag(active, "/dvs/events", tmp_path / "live", cfg=FAST)
    writer.join()
    assert result.closed and result.num_events == read_h5(converted)["t"].size
    assert_same_sequence(tmp_path / "live", converted)


def test_a_finished_bag_and_a_recorder_that_stopped(recording, tmp_path):
    src, converted = recording
    follow_bag(src, "/dvs/events", tmp_path / "finished", cfg=FAST)
    assert_same_sequence(tmp_path / "finished", converted)
    killed = tmp_path / "killed.bag.active"  # the recorder died: never indexed
    killed.write_bytes(recording_bytes(src.read_bytes())[: src.stat().st_size * 2 // 3])
    result = follow_bag(killed, "/dvs/events", tmp_path / "killed", cfg=FAST)
    assert not result.closed and 0 < result.num_events < read_h5(converted)["t"].size
    h5 = read_h5(tmp_path / "killed")
    assert h5["t"].size == result.num_events


@pytest.mark.parametrize("compression", ["BZ2", "LZ4"])
def test_compressed_chunks(recording, tmp_path, compression):
    fmt = Writer1.CompressionFormat[compression]
    packed = write_small_chunks(dvs_bag(), tmp_path / "packed.bag", fmt)
    active = tmp_path / "packed.bag.active"
    writer = threading.Thread(target=record, args=(packed, active))
    writer.start()
    follow_bag(active, "/dvs/events", tmp_path / "live", cfg=FAST)
    writer.join()
    assert_same_sequence(tmp_path / "live", recording[1])


def test_a_chunk_is_read_once_its_length_is_written(recording, tmp_path):
    data = recording_bytes(recording[0].read_bytes())
    path = tmp_path / "growing.bag.active"
    header_len = int.from_bytes(data[len(MAGIC) : len(MAGIC) + 4], "little")
    at = len(MAGIC) + 4 + header_len  # the bag header's padding, then the first record
    first = at + 4 + int.from_bytes(data[at : at + 4], "little")
    header_len = int.from_bytes(data[first : first + 4], "little")
    length_at = first + 4 + header_len
    chunk_end = length_at + 4 + int.from_bytes(data[length_at : length_at + 4], "little")
    placeholder = bytearray(data[:chunk_end])
    placeholder[length_at : length_at + 4] = bytes(4)  # the recorder writes the size last
    path.write_bytes(placeholder)
    with Ros1Tail(path) as tail:
        assert tail.poll() == []
        with open(path, "r+b") as f:
            f.seek(length_at)
            f.write(data[length_at : length_at + 4])
        messages = tail.poll()
        assert messages and {m.connection.topic for m in messages} <= {
            "/dvs/camera_info",
            "/dvs/events",
        }
        assert tail.poll() == [] and not tail.finished


def test_bad_input_ends_in_one_error(recording, tmp_path, capsys):
    not_a_bag = tmp_path / "notes.bag"
    not_a_bag.write_text("#ROSBAG V1.2\nold\n")
    with pytest.raises(DataError, match="not a ROS1 bag"):
        follow_bag(not_a_bag, "/dvs/events", tmp_path / "a", cfg=FAST)
    with pytest.raises(DataError, match="no such bag"):
        quick = FAST.model_copy(update={"wait_s": 0.1})
        follow_bag(tmp_path / "none.bag", "/dvs/events", tmp_path / "b", cfg=quick)
    wrong = ["follow", "--bag", str(recording[0]), "--events-topic", "/dvs/camera_info"]
    assert main([*wrong, "--out", str(tmp_path / "c"), "--set", "idle_s=0.5"]) == 2
    assert "is sensor_msgs/msg/CameraInfo, not events" in capsys.readouterr().err
