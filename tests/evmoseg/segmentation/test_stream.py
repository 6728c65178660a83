"""`segment --stream`: a recording segmented while it is replayed equals the offline run."""

from __future__ import annotations

import threading

import cv2
import numpy as np
import pytest

from evmoseg.data import open_sequence
from evmoseg.data.dsec.replay import replay_recording
from evmoseg.errors import DataError
from evmoseg.segmentation.config import SegmentConfig
from evmoseg.segmentation.results import read_windows
from evmoseg.segmentation.run import segment_sequence
from evmoseg.segmentation.stream import open_live, segment_stream


def masks(seg_dir):
    return [cv2.imread(str(p), cv2.IMREAD_UNCHANGED) for p in sorted(seg_dir.glob("masks/*.png"))]


def test_streamed_windows_equal_the_offline_run(tiny_data, tiny_checkpoint, tmp_path):
    cfg = SegmentConfig.model_validate(
        {"pose_refinement": {"iterations": 3}, "stream": {"poll_ms": 5, "idle_s": 1.0}}
    )
    offline = segment_sequence(
        open_sequence(tiny_data, "ta"), tiny_checkpoint, tmp_path / "offline", cfg, False
    )
    live_root = tmp_path / "live"
    src = tiny_data / "train" / "ta"
    replay = threading.Thread(target=replay_recording, args=(src, live_root / "ta", 4.0, 10))
    replay.start()  # 0.6 s of events in 0.15 s: the reader catches up after it started
    seq = open_live(live_root, "ta", cfg)
    streamed = segment_stream(seq, tiny_checkpoint, tmp_path / "streamed", cfg)
    replay.join()
    assert (streamed / "done.json").is_file()
    a, b = read_windows(offline / "windows.csv"), read_windows(streamed / "windows.csv")
    assert [r[:2] for r in a] == [r[:2] for r in b] and len(a) == 6
    for (_, _, Ta), (_, _, Tb) in zip(a, b, strict=True):
        np.testing.assert_allclose(Ta, Tb, atol=1e-6)
    for ma, mb in zip(masks(offline), masks(streamed), strict=True):
        assert np.array_equal(ma, mb)


def test_replay_refuses_to_overwrite_a_recording(tiny_data, tmp_path):
    src = tiny_data / "train" / "ta"
    replay_recording(src, tmp_path / "ta", speed=100.0)
    with pytest.raises(DataError, match="exists"):
        replay_recording(src, tmp_path / "ta", speed=100.0)


def test_a_recording_that_never_appears_ends_the_wait(tmp_path):
    cfg = SegmentConfig.model_validate({"stream": {"wait_s": 0.2}})
    with pytest.raises(DataError):
        open_live(tmp_path, "nothing", cfg)
