"""MotionSegmenter streaming inference, the segment CLI (with resume) and its scoring."""

from __future__ import annotations

import json
import subprocess
import sys

import cv2
import numpy as np
import pytest
import torch

from evaluation.motion_scores import score_motion
from evmoseg.checkpoint import load_checkpoint
from evmoseg.data import open_sequence
from evmoseg.errors import DataError, EvmosegError
from evmoseg.events import empty_events
from evmoseg.geometry import log_se3
from evmoseg.models import build_networks, lite_config
from evmoseg.pipeline import MotionSegmenter, Oracle
from evmoseg.pose_refinement import PoseRefinementConfig
from evmoseg.segmentation.config import SegmentConfig
from evmoseg.segmentation.run import segment_sequence


def segmenter(resolution=(100, 75), **model):
    cfg = lite_config().model_copy(update={"decoder_channels": (32, 16, 16), **model})
    torch.manual_seed(0)
    K = np.array([[90.0, 0, 49.5], [0, 90.0, 37.0], [0, 0, 1]])
    return MotionSegmenter(build_networks(cfg), cfg, K, resolution, resolution)


def random_events(n, w, h, t0=0, t1=100_000, seed=0):
    rng = np.random.default_rng(seed)
    return {
        "x": rng.integers(0, w, n).astype(np.uint16),
        "y": rng.integers(0, h, n).astype(np.uint16),
        "t": np.sort(rng.integers(t0, t1, n)).astype(np.int64),
        "p": rng.choice(np.array([-1, 1], np.int8), n),
    }


def test_stream_memory_and_odd_resolution():
    s = segmenter()  # 100x75: not divisible by the encoder stride 32
    r0 = s.step(random_events(3000, 100, 75), 0, 100_000)
    assert r0.mask_prob.shape == (75, 100) and 0 <= r0.mask_prob.min() <= r0.mask_prob.max() <= 1
    assert r0.flow.shape == (75, 100, 2) and r0.T_t0_t1.shape == (4, 4)
    assert len(s.memory) == 1
    r1 = s.step(random_events(3000, 100, 75, 100_000, 200_000, 1), 100_000, 200_000)
    s.reset()
    assert s.memory == []
    r1_fresh = s.step(random_events(3000, 100, 75, 100_000, 200_000, 1), 100_000, 200_000)
    assert not np.array_equal(r1.mask_prob, r1_fresh.mask_prob)  # the memory is used
    assert np.array_equal(r1_fresh.mask, r1_fresh.mask_prob >= 0.5)
    s.mask_threshold = 0.9
    r1_strict = s.step(random_events(3000, 100, 75, 100_000, 200_000, 1), 100_000, 200_000)
    assert np.array_equal(r1_strict.mask, r1_strict.mask_prob >= 0.9)
    empty = s.step(empty_events(), 200_000, 300_000)  # an empty window is a window
    assert empty.num_events == 0 and np.isfinite(empty.mask_prob).all()


def test_pose_refinement_changes_the_reported_heading_and_speed_only():
    events = random_events(3000, 100, 75)
    plain = segmenter().step(events, 0, 100_000)
    s = segmenter()
    s.pose_refinement = PoseRefinementConfig(iterations=5)
    refined = s.step(events, 0, 100_000)
    assert np.array_equal(plain.mask_prob, refined.mask_prob)  # the masks keep the net's pose
    xi0, xi = (log_se3(torch.from_numpy(r.T_t0_t1)[None])[0].numpy() for r in (plain, refined))
    assert not np.allclose(xi, xi0)
    np.testing.assert_allclose(xi[[0, 2]], xi0[[0, 2]], atol=1e-6)
    np.testing.assert_allclose(
        xi[3:] / np.linalg.norm(xi[3:]), xi0[3:] / np.linalg.norm(xi0[3:]), atol=1e-5
    )


def test_model_resolution_differs_from_sensor():
    cfg = lite_config().model_copy(update={"decoder_channels": (32, 16, 16)})
    K = np.array([[180.0, 0, 99.5], [0, 180.0, 74.5], [0, 0, 1]])
    s = MotionSegmenter(build_networks(cfg), cfg, K, (200, 150), (64, 48))
    assert torch.isclose(s.K[0, 0, 0], torch.tensor(180.0 * 64 / 200))
    r = s.step(random_events(5000, 200, 150), 0, 100_000)
    assert r.mask_prob.shape == (150, 200) and r.depth.shape == (48, 64)
    assert s.stack(random_events(5000, 200, 150), 0, 100_000).sum() != 0


def test_counts_are_rescaled_to_the_training_scale():
    cfg = lite_config().model_copy(update={"decoder_channels": (32, 16, 16)})
    K = np.array([[180.0, 0, 99.5], [0, 180.0, 74.5], [0, 0, 1]])
    events = random_events(5000, 200, 150)
    raw = MotionSegmenter(build_networks(cfg), cfg, K, (200, 150), (100, 75))
    # learned at 4 sensor pixels per model pixel (linear law): this sensor's are twice as many
    fine = cfg.model_copy(update={"counts_at_scale": 0.25, "counts_exponent": 1.0})
    scaled = MotionSegmenter(build_networks(fine), fine, K, (200, 150), (100, 75))
    torch.testing.assert_close(scaled.stack(events, 0, 100_000), 2 * raw.stack(events, 0, 100_000))
    same = cfg.model_copy(update={"counts_at_scale": 0.5})
    at_own = MotionSegmenter(build_networks(same), same, K, (200, 150), (100, 75))
    torch.testing.assert_close(at_own.stack(events, 0, 100_000), raw.stack(events, 0, 100_000))


def test_nan_output_is_reported_with_the_window_time():
    s = segmenter()
    with torch.no_grad():
        for p in s.nets["segmentation"].parameters():
            p.fill_(float("nan"))
    with pytest.raises(EvmosegError, match="window ending at 100000 us"):
        s.step(random_events(100, 100, 75), 0, 100_000)


def test_ablations_and_oracle():
    s = segmenter(use_mc=False, use_flow=False, tam=False)
    assert set(s.nets) == {"segmentation"}
    assert s.step(random_events(100, 100, 75), 0, 100_000).T_t0_t1 is None
    s = segmenter()
    oracle = Oracle(depth=torch.full((1, 1, 75, 100), 10.0), T_t0_t1=torch.eye(4)[None])
    r = s.step(random_events(100, 100, 75), 0, 100_000, oracle)
    assert np.allclose(r.T_t0_t1, np.eye(4), atol=1e-6)


def test_segment_resume_and_score(tiny_data, tiny_checkpoint, tmp_path):
    seq = open_sequence(tiny_data, "va")
    cfg = SegmentConfig(save_depth_flow=True)
    seg = segment_sequence(seq, tiny_checkpoint, tmp_path, cfg, progress=False)
    masks = sorted((seg / "masks").glob("*.png"))
    assert len(masks) == 6 and (seg / "done.json").is_file()
    m = cv2.imread(str(masks[0]), cv2.IMREAD_UNCHANGED)
    assert m.dtype == np.uint8 and m.shape == (72, 96) and set(np.unique(m)) <= {0, 255}
    times = np.loadtxt(seg / "timestamps.txt", dtype=np.int64)
    assert np.all(np.diff(times) == 100_000) and times[0] == seq.start_us + 100_000
    tum = np.loadtxt(seg / "odometry_events.txt")
    assert tum.shape == (7, 8)
    assert np.load(seg / "depth_flow/000002.npz")["flow"].shape == (72, 96, 2)
    before = [cv2.imread(str(p), cv2.IMREAD_UNCHANGED) for p in masks]
    # interrupted after three windows: the rest is recomputed with the rebuilt memory
    rows = (seg / "windows.csv").read_text().splitlines()
    (seg / "windows.csv").write_text("\n".join(rows[:3]) + "\n" + rows[3][:20])
    (seg / "done.json").unlink()
    segment_sequence(seq, tiny_checkpoint, tmp_path, cfg, progress=False)
    after = [cv2.imread(str(p), cv2.IMREAD_UNCHANGED) for p in masks]
    assert all(np.array_equal(a, b) for a, b in zip(before, after, strict=True))
    assert np.allclose(np.loadtxt(seg / "odometry_events.txt"), tum)
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "evaluation.segmentation",
            "--data-root",
            str(tiny_data),
            "--seq",
            "va",
            "--results",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr
    metrics = json.loads((seg / "metrics.json").read_text())
    # the last window ends with the recording, where no GT mask exists
    assert 0.0 <= metrics["iou"] <= 1.0 and metrics["frames"] == 5
    assert metrics["temporal_consistency_gt"] > 0.5  # GT masks follow the GT flow
    motion = score_motion(seq, seg)
    assert motion["flow"]["windows"] == 5 and motion["flow"]["epe"] >= 0
    assert 0 <= motion["depth_metric"]["delta_1.25"] <= 1
    assert motion["pose_per_window"]["windows"] == 6


def test_segment_with_oracles(tiny_data, tiny_checkpoint, tmp_path, caplog):
    """GT depth + pose and GT flow replace the predictions where the GT exists; the window that
    ends with the recording has no disparity, keeps the predictions and is warned about; a
    sequence without GT poses is a DataError before anything runs."""
    import shutil

    from evmoseg.data.ground_truth import ground_truth
    from evmoseg.segmentation.results import read_windows

    seq = open_sequence(tiny_data, "va")
    cfg = SegmentConfig(oracle_motion=True, oracle_flow=True)
    with caplog.at_level("WARNING", logger="evmoseg.segmentation"):
        seg = segment_sequence(seq, tiny_checkpoint, tmp_path, cfg, progress=False)
    rows = read_windows(seg / "windows.csv")
    assert len(rows) == 6 and (seg / "done.json").is_file()
    gt = ground_truth(seq)
    for t0, t1, T in rows[:-1]:
        np.testing.assert_allclose(T, gt.motion(t0, t1, 5000), atol=1e-5)
    assert gt.depth(rows[-1][1], 5000) is None
    assert f"window ending {rows[-1][1]} us" in caplog.text
    root = tmp_path / "no_poses"
    shutil.copytree(tiny_data / "val" / "va", root / "val" / "va")
    (root / "val" / "va" / "gt" / "poses.txt").unlink()
    with pytest.raises(DataError, match="oracle_motion: no GT pose"):
        segment_sequence(open_sequence(root, "va"), tiny_checkpoint, tmp_path, cfg, progress=False)


def test_segment_starts_over_for_another_checkpoint_or_config(tiny_data, tiny_checkpoint, tmp_path):
    seq = open_sequence(tiny_data, "va")
    seg = segment_sequence(seq, tiny_checkpoint, tmp_path, SegmentConfig(), progress=False)
    first = (seg / "windows.csv").read_text()
    # a folder left by another run (here: other config) is not resumed, nothing of it is kept
    (seg / "masks" / "000099.png").write_bytes(b"stale")
    run = json.loads((seg / "run.json").read_text())
    assert len(run["checkpoint_sha256"]) == 64
    segment_sequence(seq, tiny_checkpoint, tmp_path, SegmentConfig(tam_memory=2), progress=False)
    assert not (seg / "masks" / "000099.png").exists()
    assert len(list((seg / "masks").glob("*.png"))) == 6
    assert json.loads((seg / "run.json").read_text())["config"]["tam_memory"] == 2
    # the same run again resumes (a finished folder is kept as it is)
    (seg / "masks" / "000099.png").write_bytes(b"kept")
    segment_sequence(seq, tiny_checkpoint, tmp_path, SegmentConfig(tam_memory=2), progress=False)
    assert (seg / "masks" / "000099.png").exists()
    assert (seg / "windows.csv").read_text().count("\n") == first.count("\n")


def test_segment_writes_the_probabilities_behind_its_masks(tiny_data, tiny_checkpoint, tmp_path):
    """probabilities/ holds round(255 p) of every window; the masks are p >= the threshold; a
    folder of an older layout (no probabilities) is redone, not resumed."""
    import cv2

    from evmoseg.checkpoint import checkpoint_mask_threshold

    seq = open_sequence(tiny_data, "va")
    seg = segment_sequence(seq, tiny_checkpoint, tmp_path, SegmentConfig(), progress=False)
    probs = sorted((seg / "probabilities").glob("*.png"))
    masks = sorted((seg / "masks").glob("*.png"))
    assert [p.name for p in probs] == [m.name for m in masks] and len(probs) == 6
    threshold = checkpoint_mask_threshold(load_checkpoint(tiny_checkpoint))
    for p, m in zip(probs, masks, strict=True):
        prob = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
        mask = cv2.imread(str(m), cv2.IMREAD_UNCHANGED) == 255
        assert prob.dtype == np.uint8 and prob.shape == mask.shape
        # the mask was cut from the unrounded p: only pixels within half a step may differ
        near = np.abs(prob / 255.0 - threshold) <= 0.5 / 255
        assert np.array_equal((prob / 255.0 >= threshold)[~near], mask[~near])
    run = json.loads((seg / "run.json").read_text())
    (seg / "run.json").write_text(json.dumps({k: v for k, v in run.items() if k != "layout"}))
    for p in probs:
        p.unlink()
    segment_sequence(seq, tiny_checkpoint, tmp_path, SegmentConfig(), progress=False)
    assert len(list((seg / "probabilities").glob("*.png"))) == 6


def test_wrong_checkpoint(tiny_data, tmp_path):
    seq = open_sequence(tiny_data, "va")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(DataError, match="bad.pt: cannot read as a checkpoint"):
        segment_sequence(seq, bad, tmp_path, SegmentConfig(), progress=False)
    with pytest.raises(DataError, match="checkpoint not found"):
        segment_sequence(seq, tmp_path / "none.pt", tmp_path, SegmentConfig(), progress=False)


def test_score_split_sums_over_sequences(tiny_data, tiny_checkpoint, tmp_path):
    from evaluation.split import score_split

    summary = score_split(tiny_data, "train", tiny_checkpoint, tmp_path, progress=False)
    assert summary["sequences"] == ["ta", "tb"]
    per = summary["per_sequence"].values()
    inter, union = sum(m["intersection"] for m in per), sum(m["union"] for m in per)
    assert summary["iou"] == pytest.approx(inter / union)
    assert json.loads((tmp_path / "summary.json").read_text())["split"] == "train"
    with pytest.raises(DataError, match="no sequences in this split"):
        score_split(tiny_data, "test", tiny_checkpoint, tmp_path, progress=False)


def test_model_card_from_scores(tiny_data, tiny_checkpoint, tmp_path):
    from evaluation.model_card import model_card
    from evaluation.split import score_split

    summary = score_split(tiny_data, "val", tiny_checkpoint, tmp_path, progress=False)
    card = model_card(tiny_checkpoint, summary, "2 steps per stage")
    assert f"{summary['iou']:.3f}" in card and "va" in card and "2 steps per stage" in card
    ckpt = load_checkpoint(tiny_checkpoint)
    threshold, memory = ckpt["mask_threshold"], ckpt["model_config"]["tam_memory"]
    assert f"probability reaches {threshold:.2f}: the threshold that scored best" in card
    assert f"temporal attention on (memory: {memory} previous window" in card
    assert "`make train-lite`" in card  # a tmp training folder: the variant's own recipe
    assert "--checkpoint out/train/lite/segmentation/best.pt" in card
    ckpt["config"]["out_dir"] = "out/train/lite/segmentation_varied"  # the fine-tune's folder
    torch.save(ckpt, tmp_path / "varied.pt")
    card = model_card(tmp_path / "varied.pt", summary)
    assert "`make train-varied`" in card and "`configs/sim/dataset_varied.yaml`" in card
    assert "--checkpoint out/train/lite/segmentation_varied/best.pt" in card
