"""Windows dataset: stacks, ground truth and augmentation of DSEC-layout sequences."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from evmoseg.data.dsec import DsecSequence
from evmoseg.data.windows_dataset import AugmentConfig, WindowDataConfig, WindowDataset
from evmoseg.sim.config import load_profile
from evmoseg.sim.generate import generate_sequence


@pytest.fixture(scope="module")
def seq_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("win") / "train" / "s"
    generate_sequence(out, load_profile("city"), 0.5, (96, 72), seed=2, progress=False)
    return out


def test_samples_at_model_resolution(seq_dir):
    ds = WindowDataset([seq_dir], WindowDataConfig(resolution=(64, 48)))
    assert len(ds) == 5
    s = ds[2]
    assert s["stack"].shape == (10, 48, 64) and s["image_fwd"].shape == (1, 48, 64)
    seq = DsecSequence(seq_dir)
    ev = seq.events(int(s["t0_us"]), int(s["t1_us"]))
    # every event lands in the resized stack (coordinates scaled, not resampled)
    assert s["stack"].sum() == ev["p"].sum() and s["stack_rev"].sum() == -ev["p"].sum()
    assert np.isclose(float(s["K"][0, 0]), seq.calibration.K_rect0[0, 0] * 64 / 96)
    assert bool(s["has_pose"]) and bool(s["has_mask_fwd"]) and bool(s["has_flow_fwd"])
    assert s["depth_fwd"].max() > 0 and float(s["image_bwd"].max()) <= 1.0
    # flow is scaled with the image; invalid pixels carry zero, not the PNG's -256 px
    assert s["flow_fwd"][:, ~s["flow_fwd_valid"][0]].abs().max() == 0
    T = s["T_t0_t1"].double()
    assert torch.allclose(T[:3, :3] @ T[:3, :3].T, torch.eye(3, dtype=T.dtype), atol=1e-5)
    assert not bool(ds[4]["has_depth_fwd"])  # the last window's end has no disparity GT


def test_counts_rescaled_to_the_model_scale_augmentation_included(seq_dir):
    cfg = WindowDataConfig(resolution=(64, 48))
    raw = WindowDataset([seq_dir], cfg)[2]["stack"]
    # the sample's scale is 64 / 96: at counts_at_scale 1/3 its counts double
    torch.testing.assert_close(
        WindowDataset([seq_dir], cfg, counts=(1 / 3, 1.0))[2]["stack"], 2 * raw
    )
    aug = cfg.model_copy(update={"augment": AugmentConfig(enabled=True, hflip=0.0)})
    plain, scaled = (
        WindowDataset([seq_dir], aug),
        WindowDataset([seq_dir], aug, counts=(1.0, 1.5)),
    )
    sx, sy = plain.sample_transform(2, 96, 72)[:2]
    factor = float(np.sqrt(sx * sy)) ** 1.5  # the augmented scale, not the unaugmented 2/3
    assert not np.isclose(factor, 2 / 3)
    torch.testing.assert_close(scaled[2]["stack"], factor * plain[2]["stack"])


def test_augmentation_deterministic_and_consistent(seq_dir):
    aug = AugmentConfig(enabled=True, crop=(48, 32), hflip=1.0)
    ds = WindowDataset([seq_dir], WindowDataConfig(resolution=(64, 48), augment=aug), seed=3)
    a, b = ds[1], ds[1]
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert a["stack"].shape == (10, 32, 48)
    ds.set_epoch(1)
    assert not torch.equal(ds[1]["stack"], a["stack"])
    # flipped: the principal point mirrors and the flow's u component changes sign
    plain = WindowDataset([seq_dir], WindowDataConfig(resolution=(64, 48)))[1]
    assert a["K"][0, 2] != plain["K"][0, 2]
    noflip = AugmentConfig(enabled=True, crop=(48, 32), hflip=0.0)
    ds2 = WindowDataset([seq_dir], WindowDataConfig(resolution=(64, 48), augment=noflip), seed=3)
    c = ds2[1]
    assert torch.allclose(a["flow_fwd"][0], -c["flow_fwd"][0].flip(-1))
    assert torch.equal(a["mask_fwd"], c["mask_fwd"].flip(-1))
    assert np.isclose(float(a["K"][0, 2]), 47 - float(c["K"][0, 2]))
