"""The per-track motion decision of applications.keypoints: evidence and hysteresis by hand, the
tracker with it on frames with a known moving square, rigid flow of a known motion, tracks.csv
with the evidence, the per-frame mode unchanged, and the overlay colours of removed tracks."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from conftest import texture

from applications.keypoints.config import ClassifierConfig, OverlayConfig, TrackerConfig
from applications.keypoints.epipolar import epipolar_distance_px, fundamental_fit
from applications.keypoints.motion import (
    Reason,
    TrackMotionClassifier,
    mask_evidence,
    residual_evidence,
)
from applications.keypoints.overlay import FILTERED_COLOUR, GEOMETRY_COLOUR, write_overlay
from applications.keypoints.rigid_flow import RigidMotion
from applications.keypoints.tracker import FrameCues, KltTracker, TrackStatus, on_mask
from applications.keypoints.tracklog import COLUMNS, TrackLog, read_tracks_csv, write_tracks_csv

S = TrackStatus
CFG = ClassifierConfig(mode="track", enter=4.0, exit=0.0, clamp=8.0, logit_clip=3.0)


BACKGROUND = texture((320, 420), 0)
PATCH = texture((80, 80), 5)


def frame(k: int) -> tuple[np.ndarray, np.ndarray]:
    """Frame k (240, 320): the background shifted by (1.0, 0.5) px per frame, an 80x80 patch
    moving by (-4, 0) px per frame over it; and the patch's mask (240, 320) bool."""
    M = np.float32([[1, 0, 1.0 * k], [0, 1, 0.5 * k]])
    img = cv2.warpAffine(BACKGROUND, M, (420, 320), flags=cv2.INTER_LINEAR)[40:280, 50:370]
    x0, y0 = 200 - 4 * k, 80
    img[y0 : y0 + 80, x0 : x0 + 80] = PATCH
    mask = np.zeros(img.shape, bool)
    mask[y0 : y0 + 80, x0 : x0 + 80] = True
    return img, mask


# --- evidence and hysteresis --------------------------------------------------------------------
def test_evidence_by_hand():
    p = np.array([0.5, 0.9, 1.0, 0.0, np.nan])
    np.testing.assert_allclose(mask_evidence(p, 2.0, 3.0), [0.0, 2 * np.log(9), 6.0, -6.0, 0.0])
    r = np.array([0.5, 1.0, 1.5, 2.0, 10.0, np.nan])
    np.testing.assert_allclose(residual_evidence(r, 3.0, 1.0), [0, 0, 1.5, 3.0, 3.0, 0])
    np.testing.assert_allclose(residual_evidence(r, 3.0, 1.0, 0.4), [-0.2, 0, 1.5, 3, 3, 0])


def test_one_frame_of_mask_does_not_flip_a_track_but_a_moving_one_turns():
    clf = TrackMotionClassifier(CFG)
    ids = np.array([0, 1])
    assert not clf.start(ids, np.array([-3.0, 0.0])).any()
    history = []
    # track 0: static, one flickering frame on the mask; track 1: on a moving object
    for p0 in (0.01, 0.01, 0.99, 0.01, 0.01):
        e = mask_evidence(np.array([p0, 0.99]), 1.0, 3.0)
        history.append(clf.update(ids, e, np.zeros(2)).tolist())
    assert [h[0] for h in history] == [False] * 5
    assert [h[1] for h in history] == [False, True, True, True, True]  # 3, 6 >= 4, clamp 8
    np.testing.assert_allclose(clf.log_odds(ids), [-8.0, 8.0])
    assert clf.reason(ids).tolist() == [Reason.NONE, Reason.MASK]
    # hysteresis: one frame off the mask does not bring a moving track back, three do
    off = mask_evidence(np.array([0.01]), 1.0, 3.0)  # -3 (clipped)
    back = [clf.update(ids[1:], off, np.zeros(1))[0] for _ in range(3)]
    assert back == [True, True, False]  # 8 - 3 = 5, 2 > exit 0, -1 <= 0


def test_geometry_moves_a_track_the_mask_misses():
    clf = TrackMotionClassifier(CFG)
    ids = np.array([7])
    clf.start(ids, np.array([0.0]))
    mask, geometry = clf.evidence(np.array([0.3]), np.array([5.0]), np.array([np.nan]))
    assert geometry[0] == pytest.approx(CFG.epipolar_weight)
    moving = [clf.update(ids, np.zeros(1), geometry)[0] for _ in range(4)]
    assert moving == [False, False, False, True] and clf.reason(ids)[0] == Reason.GEOMETRY


def test_hysteresis_thresholds_are_checked():
    with pytest.raises(ValueError, match="exit < enter"):
        ClassifierConfig(enter=1.0, exit=2.0)


# --- the tracker --------------------------------------------------------------------------------
def run_tracker(mode: str, masks: list[np.ndarray], frames: list[np.ndarray]):
    classifier = ClassifierConfig(mode=mode, enter=4.0, exit=0.0)
    tracker = KltTracker(TrackerConfig(), classifier)
    steps = []
    for img, m in zip(frames, masks, strict=True):
        if mode == "track":
            steps.append(tracker.step(img, cues=FrameCues(np.where(m, 0.97, 0.02))))
        else:
            steps.append(tracker.step(img, m))
    return steps


def test_per_track_removes_the_moving_patch_and_survives_a_flicker():
    frames, masks = zip(*(frame(k) for k in range(8)), strict=True)
    flicker = [m.copy() for m in masks]
    flicker[3][:, :120] = True  # one frame the mask also covers the static left third
    steps = run_tracker("track", flicker, list(frames))
    first = steps[0]
    assert first.evidence is not None and first.evidence.shape == (len(first), 4)
    static_ids = set(first.ids[first.kept & ~on_mask(first.xy, masks[0])].tolist())
    inner = cv2.erode(masks[0].astype(np.uint8), np.ones((17, 17), np.uint8)) > 0
    on_patch = first.ids[on_mask(first.xy, inner)]  # corners on the edge follow the background
    assert len(on_patch) >= 1
    removed = set()
    for step in steps:
        removed |= set(step.ids[np.isin(step.status, (S.MASKED, S.BLOCKED))].tolist())
        assert not np.any(step.kept & (step.evidence[:, 0] >= 4.0))  # no kept moving track
    assert set(on_patch.tolist()) <= removed  # every track on the patch is removed ...
    left = {int(i) for i, (x, _) in zip(first.ids, first.xy, strict=True) if x < 110}
    assert left & static_ids and not (left & static_ids & removed)  # ... none by the flicker
    # the per-frame filter removes the static tracks the flicker covered
    frame_steps = run_tracker("frame", flicker, list(frames))
    masked = {int(i) for s in frame_steps for i in s.ids[s.status == S.MASKED]}
    assert masked & left
    assert frame_steps[3].evidence is None


def test_frame_mode_is_the_paper_filter():
    frames, masks = zip(*(frame(k) for k in range(5)), strict=True)
    plain, framed = KltTracker(TrackerConfig()), KltTracker(TrackerConfig(), ClassifierConfig())
    for img, m in zip(frames, masks, strict=True):
        a, b = plain.step(img, m), framed.step(img, m)
        for name in ("ids", "xy", "status", "age"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        assert b.evidence is None and b.reason is None


def test_fundamental_fit_returns_the_matrix_of_its_inliers():
    rng = np.random.default_rng(3)
    K = np.array([[200.0, 0, 160], [0, 200, 120], [0, 0, 1]])
    X = np.c_[rng.uniform(-4, 4, (30, 2)), rng.uniform(5, 20, 30)]
    p0, p1 = X @ K.T, (X - [0.3, 0.1, 0.5]) @ K.T
    xy0, xy1 = p0[:, :2] / p0[:, 2:], p1[:, :2] / p1[:, 2:]
    xy1[:3] += 8.0
    inliers, F = fundamental_fit(xy0, xy1, 1.0, 0.99, np.random.default_rng(0))
    d = epipolar_distance_px(F[None], xy0, xy1)[0]
    np.testing.assert_array_equal(d <= 1.0, inliers)
    assert d[:3].min() > 2.0 and fundamental_fit(xy0[:5], xy1[:5], 1.0, 0.99, rng)[1] is None


def test_rigid_flow_of_a_sideways_camera():
    K = np.array([[100.0, 0, 50], [0, 100, 40], [0, 0, 1]])
    T = np.eye(4)
    T[0, 3] = 0.2  # the camera at t1 sits 0.2 m left of t0: points appear 0.2 m right at t0
    depth = np.full((80, 100), 5.0, np.float32)
    depth[0, 0] = 0.0  # no depth there
    motion = RigidMotion(depth, T, K, (100, 80), scale=0.5)
    d = motion.displacement(np.array([[30.0, 20.0], [0.0, 0.0]]))
    np.testing.assert_allclose(d[0], [-100 * 0.2 / 5 * 0.5, 0.0])  # (p - p0) * scale
    assert np.isnan(d[1]).all()


def test_rigid_flow_reads_the_depth_where_the_point_falls_on_the_model_grid():
    K = np.array([[200.0, 0, 100], [0, 200, 80], [0, 0, 1]])  # a 200x160 sensor
    T = np.eye(4)
    T[0, 3] = 0.2
    depth = np.full((40, 50), 10.0, np.float32)  # the model grid: a quarter of the sensor's
    depth[30:, 40:] = 2.0  # a near object in the lower right
    motion = RigidMotion(depth, T, K, (200, 160), scale=1.0)
    d = motion.displacement(np.array([[180.0, 140.0], [60.0, 40.0]]))
    np.testing.assert_allclose(d[:, 0], [-200 * 0.2 / 2, -200 * 0.2 / 10])


# --- outputs ------------------------------------------------------------------------------------
def small_log() -> TrackLog:
    """Two frames: a kept track, a track removed by the mask, one removed by geometry."""
    nan = np.nan
    return TrackLog(
        track_id=np.array([0, 1, 2, 0, 1, 2]),
        t_us=np.array([0, 0, 0, 50_000, 50_000, 50_000]),
        xy=np.array([[20, 20], [60, 30], [100, 50]] * 2, np.float32),
        status=np.array([S.NEW, S.NEW, S.NEW, S.TRACKED, S.MASKED, S.SHADOW], np.int8),
        evidence=np.array(
            [[-3, 0.05, nan, nan], [3, 0.9, nan, nan], [0, 0.4, nan, nan]]
            + [[-6, 0.05, 0.2, 0.1], [6, 0.95, 0.3, 0.2], [5, 0.3, 4.0, 6.0]],
            np.float32,
        ),
        reason=np.array([0, 0, 0, 0, Reason.MASK, Reason.GEOMETRY], np.int8),
    )


def test_tracks_csv_has_the_decision_and_its_evidence(tmp_path):
    log = small_log()
    write_tracks_csv(tmp_path / "tracks.csv", log)
    lines = (tmp_path / "tracks.csv").read_text().splitlines()
    assert lines[0] == ",".join(COLUMNS)
    assert lines[0].endswith("status,decision,removed_by,log_odds,p_moving,epipolar_px,flow_px")
    assert lines[1] == "0,0,20.000,20.000,new,static,,-3.000,0.050,,"
    assert lines[6] == "2,50000,100.000,50.000,shadow,moving,geometry,5.000,0.300,4.000,6.000"
    back = read_tracks_csv(tmp_path / "tracks.csv")
    np.testing.assert_array_equal(back.status, log.status)
    np.testing.assert_allclose(back.evidence, log.evidence, atol=1e-3)
    assert back.removed_by().tolist() == [0, 0, 0, 0, Reason.MASK, Reason.GEOMETRY]
    # the per-frame filter: no evidence, every filtered row removed by the mask
    plain = TrackLog(log.track_id, log.t_us, log.xy, log.status)
    write_tracks_csv(tmp_path / "plain.csv", plain)
    assert (tmp_path / "plain.csv").read_text().splitlines()[5] == (
        "1,50000,60.000,30.000,masked,moving,mask,,,,"
    )
    back = read_tracks_csv(tmp_path / "plain.csv")
    assert back.evidence is None and back.removed_by()[5] == Reason.MASK


class _Frames:
    """Two 160x120 gray frames at the log's times (what write_overlay reads)."""

    timestamps_us = np.array([0, 50_000])

    def __len__(self) -> int:
        return 2

    def read(self, index: int) -> np.ndarray:
        return np.full((120, 160), 128, np.uint8)


def test_overlay_colours_of_removed_tracks(tmp_path):
    path = tmp_path / "overlay.png"
    cfg = OverlayConfig(frames=2, columns=2)
    write_overlay(path, _Frames(), small_log(), np.zeros(0, np.int64), None, None, cfg, 0)
    img = cv2.imread(str(path))
    tile = img[22:, 320:]  # the second frame (legend bar above, tiles scaled to 320 px)

    def count(colour) -> int:
        return int(np.all(tile == np.array(colour, np.uint8), axis=2).sum())

    assert count(FILTERED_COLOUR) > 10 and count(GEOMETRY_COLOUR) > 10
    near = tile[95:105, 195:205]  # around the geometry-removed track (100, 50) * 2
    assert np.all(near == np.array(GEOMETRY_COLOUR, np.uint8), axis=2).any()
