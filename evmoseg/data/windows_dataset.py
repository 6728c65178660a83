"""Torch dataset of 100 ms event windows with everything the paper's losses need.

One sample = one window [t0, t1) of one sequence (any format `evmoseg.data` opens: DSEC layout,
EV-IMO family), at the model's input resolution; the ground truth comes through
`evmoseg.data.ground_truth` and is absent (has_* False, zeros) where the format has none:
  stack, stack_rev: (Nb, H, W) event frame stacks of the window and of its time reversal
  image_bwd, image_fwd: (1, H, W) gray frames in [0, 1] at t0 and t1 (in the event view)
  K: (3, 3) intrinsics of the sample (after resizing and augmentation)
  depth_bwd, depth_fwd: (1, H, W) metres from the disparity GT at t0 / t1 (0 = unknown)
  flow_fwd (t0 -> t1) and flow_bwd (t1 -> t0): (2, H, W) px with valid masks (1, H, W)
  mask_bwd, mask_fwd: (1, H, W) moving-object GT at t0 / t1 (float 0/1), mask_valid (1, H, W)
  T_t0_t1: (4, 4) GT camera motion (maps points from the camera at t1 to the camera at t0)
  prev_stacks: (history, Nb, H, W) stacks of the previous windows, oldest first (zeros before
  the recording starts, has_prev (history,) says which are real); baseline_m: stereo baseline
  has_*: bool flags for each optional ground truth, t0_us / t1_us, seq index.
`gt_kinds` names the kinds read (image, depth, flow, mask, pose; default all): a training
stage asks only for those its loss uses, the others come as absent (has_* False, zeros), which
saves the decoding of PNGs no loss reads.
Windows start at the first event every stride (`anchor: start`), or end at every mask time
(`anchor: masks`, e.g. EV-IMO, whose GT frames come at their own rate).
Events are binned directly at the target resolution (coordinates scaled), so no event is lost
or smeared by resizing. Augmentation (scale, crop, horizontal flip) is drawn from a generator
seeded by (seed, epoch, index): a sample is the same in every run, worker count and resume.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, NamedTuple

import cv2
import numpy as np
import torch
from pydantic import Field, PositiveFloat, PositiveInt
from torch.utils.data import Dataset

from evmoseg.config import Config
from evmoseg.data.config import DataConfig
from evmoseg.data.ground_truth import GroundTruth, ground_truth
from evmoseg.data.masks import MaskConfig
from evmoseg.data.sequence import Sequence, open_sequence_path
from evmoseg.data.windows import window_bounds
from evmoseg.errors import DataError
from evmoseg.events.array import Events, rescale
from evmoseg.events.frame_stack import count_factor, event_frame_stack
from evmoseg.events.reversal import reverse_events
from evmoseg.geometry import flip_pose


class AugmentConfig(Config):
    """The paper's augmentation: random scale, random crop, horizontal flip."""

    enabled: bool = True
    scale: tuple[PositiveFloat, PositiveFloat] = (0.8, 1.25)
    crop: tuple[PositiveInt, PositiveInt] | None = None  # (width, height); None: the model's
    hflip: float = Field(0.5, ge=0, le=1)  # probability


class WindowDataConfig(Config):
    """Windows of a list of sequences, resized to `resolution` (width, height)."""

    resolution: tuple[PositiveInt, PositiveInt] = (320, 240)
    window_ms: int = Field(100, gt=0)
    stride_ms: int | None = Field(None, gt=0)
    num_bins: int = Field(10, ge=1)
    time_tolerance_us: int = Field(5000, ge=0)  # how far a frame / label may be from a window end
    history: int = Field(0, ge=0)  # previous windows whose stacks come with each sample (memory)
    anchor: Literal["start", "masks"] = "start"
    augment: AugmentConfig = AugmentConfig(enabled=False)


GroundTruthKind = Literal["image", "depth", "flow", "mask", "pose"]
ALL_GROUND_TRUTH: frozenset[GroundTruthKind] = frozenset(("image", "depth", "flow", "mask", "pose"))


class SampleTransform(NamedTuple):
    """How a sample's grid comes from a source grid: pixel (x, y) of the source lands at
    ((x + 0.5) * sx - 0.5 - ox, (y + 0.5) * sy - 0.5 - oy) of the (width, height) sample, then
    mirrored left-right when flip."""

    sx: float
    sy: float
    ox: int
    oy: int
    flip: bool
    width: int
    height: int


def resample(img: np.ndarray, tf: SampleTransform, interp: int) -> np.ndarray:
    """(H, W[, C]) image on the source grid -> (height, width[, C]) on the sample grid."""
    sx, sy, ox, oy, flip, w, h = tf
    M = np.array([[sx, 0, 0.5 * sx - 0.5 - ox], [0, sy, 0.5 * sy - 0.5 - oy]], np.float32)
    out = cv2.warpAffine(img, M, (w, h), flags=interp, borderMode=cv2.BORDER_CONSTANT)
    return out[:, ::-1].copy() if flip else out


def resample_flow(flow: np.ndarray, tf: SampleTransform, interp: int) -> np.ndarray:
    """(H, W, 2) flow in px of the source grid -> (height, width, 2) px of the sample grid."""
    f = resample(flow, tf, interp) * np.array([tf.sx, tf.sy], np.float32)
    if tf.flip:
        f[..., 0] *= -1
    return f


@dataclass
class _Window:
    seq: int
    t0_us: int
    t1_us: int


class WindowDataset(Dataset):
    """All full windows of `sequences` (folders or files of any registered format)."""

    def __init__(
        self,
        sequences: list[str | Path],
        config: WindowDataConfig,
        seed: int = 0,
        masks: MaskConfig | None = None,
        gt_kinds: frozenset[GroundTruthKind] = ALL_GROUND_TRUTH,
        stacks: bool = True,
        counts: tuple[float, float] | None = None,
    ):
        """stacks=False leaves out the event stacks (stack, stack_rev, prev_stacks): for
        samples whose network inputs come from elsewhere (`evmoseg.train.input_cache`).
        counts: the model's (counts_at_scale, counts_exponent) (`ModelConfig`), to rescale the
        counts of every stack from the sample's own scale, augmentation included."""
        unknown = set(gt_kinds) - ALL_GROUND_TRUTH
        if unknown:
            raise ValueError(f"unknown ground-truth kinds {sorted(unknown)}")
        self.config, self.seed, self.epoch = config, seed, 0
        self.load, self.stacks = frozenset(gt_kinds), stacks
        self.counts = counts
        self.masks = masks or MaskConfig()
        self.tol = config.time_tolerance_us
        # the training loop switches augmentation off for the last epochs
        self.augment = config.augment.enabled
        self.paths = [Path(p) for p in sequences]
        self._seqs: dict[int, tuple[Sequence, GroundTruth]] = {}
        self._pid = os.getpid()
        self.windows: list[_Window] = []
        for i in range(len(self.paths)):
            seq, gt = self.sequence(i)
            for t0, t1 in self._window_bounds(seq, gt):
                self.windows.append(_Window(i, t0, t1))
        if not self.windows:
            raise ValueError(f"no full {config.window_ms} ms window in {len(self.paths)} sequences")

    def _window_bounds(self, seq: Sequence, gt: GroundTruth) -> list[tuple[int, int]]:
        cfg = self.config
        if cfg.anchor == "start":
            return list(window_bounds(seq.start_us, seq.end_us, cfg.window_ms, cfg.stride_ms))
        if gt.mask_times_us is None:
            raise DataError(seq.path, "windows anchored at the masks, but it has no masks")
        span = cfg.window_ms * 1000
        ends = gt.mask_times_us[
            (gt.mask_times_us - span >= seq.start_us) & (gt.mask_times_us <= seq.end_us)
        ]
        return [(int(t1) - span, int(t1)) for t1 in ends]

    def set_epoch(self, epoch: int) -> None:
        """Augmentations depend on the epoch (set by the training loop before each epoch)."""
        self.epoch = epoch

    def __len__(self) -> int:
        return len(self.windows)

    def sequence(self, i: int) -> tuple[Sequence, GroundTruth]:
        """Sequence i and its ground truth, opened on first use in this process (h5 handles must
        not cross a fork: a data-loader worker reopens what its parent had open)."""
        if self._pid != os.getpid():
            self._seqs, self._pid = {}, os.getpid()
        if i not in self._seqs:
            seq = open_sequence_path(self.paths[i], DataConfig(masks=self.masks))
            self._seqs[i] = (seq, ground_truth(seq))
        return self._seqs[i]

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_seqs"] = {}
        return state

    # --- geometry of one sample -----------------------------------------------------------------
    def sample_transform(self, index: int, width: int, height: int) -> SampleTransform:
        """From the sensor grid (width, height) to sample `index` (resize, augmentation)."""
        W, H = self.config.resolution
        sx, sy = W / width, H / height
        aug = self.config.augment
        ox = oy = 0
        flip = False
        out_w, out_h = W, H
        if self.augment:
            rng = np.random.default_rng((self.seed, self.epoch, index))
            s = rng.uniform(*aug.scale)
            out_w, out_h = aug.crop or (W, H)
            s = max(s, out_w / W, out_h / H)  # the crop must fit in the scaled image
            sx, sy = sx * s, sy * s
            scaled_w, scaled_h = int(round(width * sx)), int(round(height * sy))
            ox = int(rng.integers(0, scaled_w - out_w + 1))
            oy = int(rng.integers(0, scaled_h - out_h + 1))
            flip = bool(rng.random() < aug.hflip)
        return SampleTransform(sx, sy, ox, oy, flip, out_w, out_h)

    def model_grid_transform(self, index: int) -> SampleTransform:
        """From the unaugmented model grid (`config.resolution`) to sample `index`: the
        augmentation alone."""
        width, height = self.sequence(self.windows[index].seq)[0].resolution
        W, H = self.config.resolution
        tf = self.sample_transform(index, width, height)
        return tf._replace(sx=tf.sx * width / W, sy=tf.sy * height / H)

    def _stack(self, ev: Events, t0: int, t1: int, tf) -> np.ndarray:
        sx, sy, ox, oy, flip, w, h = tf
        sub = rescale(ev, sx, sy, w, h, ox, oy)
        if flip:
            sub["x"] = (w - 1) - sub["x"]
        stack = event_frame_stack(sub, t0, t1, self.config.num_bins, h, w)
        if self.counts is not None:
            stack *= count_factor(sx, sy, *self.counts)
        return stack

    def _flow(self, flow: np.ndarray, valid: np.ndarray, tf) -> tuple[np.ndarray, np.ndarray]:
        f = resample_flow(flow, tf, cv2.INTER_NEAREST)
        v = resample(valid.astype(np.uint8), tf, cv2.INTER_NEAREST) > 0
        f[~v] = 0.0
        return f, v

    def _K(self, K_sensor: np.ndarray, tf) -> np.ndarray:
        sx, sy, ox, oy, flip, w, _ = tf
        K = K_sensor.copy()
        K[0, 0], K[1, 1] = K[0, 0] * sx, K[1, 1] * sy
        K[0, 2] = (K[0, 2] + 0.5) * sx - 0.5 - ox
        K[1, 2] = (K[1, 2] + 0.5) * sy - 0.5 - oy
        if flip:
            K[0, 2] = (w - 1) - K[0, 2]
        return K

    def __getitem__(self, index: int) -> dict[str, torch.Tensor]:
        win = self.windows[index]
        seq, gt = self.sequence(win.seq)
        t0, t1, tol = win.t0_us, win.t1_us, self.tol
        width, height = seq.resolution
        tf = self.sample_transform(index, width, height)
        w, h = tf.width, tf.height
        sample: dict[str, torch.Tensor] = {
            "K": torch.from_numpy(self._K(gt.K, tf)).float(),
            "t0_us": torch.tensor(t0),
            "t1_us": torch.tensor(t1),
            "seq": torch.tensor(win.seq),
        }
        if self.stacks:
            ev = seq.events(t0, t1)
            sample["stack"] = torch.from_numpy(self._stack(ev, t0, t1, tf))
            rev = reverse_events(ev, t0, t1)
            sample["stack_rev"] = torch.from_numpy(self._stack(rev, t0, t1, tf))
        zeros1 = np.zeros((1, h, w), np.float32)
        load = self.load
        for name, t in (("image_bwd", t0), ("image_fwd", t1)):
            img = gt.gray(t, tol) if "image" in load else None
            img = None if img is None else resample(img, tf, cv2.INTER_LINEAR)
            sample[f"has_{name}"] = torch.tensor(img is not None)
            sample[name] = torch.from_numpy(zeros1 if img is None else img[None])
        for name, t in (("depth_bwd", t0), ("depth_fwd", t1)):
            d = gt.depth(t, tol) if "depth" in load else None
            d = None if d is None else resample(d, tf, cv2.INTER_NEAREST)
            sample[f"has_{name}"] = torch.tensor(d is not None)
            sample[name] = torch.from_numpy(zeros1 if d is None else d[None])
        for name, ta, tb in (("flow_fwd", t0, t1), ("flow_bwd", t1, t0)):
            f = gt.flow(ta, tb, tol) if "flow" in load else None
            f = None if f is None else self._flow(*f, tf)
            sample[f"has_{name}"] = torch.tensor(f is not None)
            flow = np.zeros((2, h, w), np.float32) if f is None else f[0].transpose(2, 0, 1)
            valid = np.zeros((1, h, w), bool) if f is None else f[1][None]
            sample[name] = torch.from_numpy(np.ascontiguousarray(flow))
            sample[f"{name}_valid"] = torch.from_numpy(valid)
        for name, t in (("mask_bwd", t0), ("mask_fwd", t1)):
            m = gt.mask(t, tol) if "mask" in load else None
            sample[f"has_{name}"] = torch.tensor(m is not None)
            moving = valid = None
            if m is not None:
                moving = resample(m.moving.astype(np.uint8), tf, cv2.INTER_NEAREST)
                valid = resample((~m.ignore).astype(np.uint8), tf, cv2.INTER_NEAREST)
            sample[name] = torch.from_numpy(
                zeros1 if m is None else moving.astype(np.float32)[None]
            )
            sample[f"{name}_valid"] = torch.from_numpy(
                np.zeros((1, h, w), bool) if m is None else (valid > 0)[None]
            )
        T = gt.motion(t0, t1, tol) if "pose" in load else None
        sample["has_pose"] = torch.tensor(T is not None)
        T = torch.from_numpy(np.eye(4) if T is None else T)
        # a mirrored image is the view of a mirrored world
        sample["T_t0_t1"] = (flip_pose(T) if tf.flip else T).float()
        sample["baseline_m"] = torch.tensor(gt.baseline_m, dtype=torch.float32)
        if self.config.history:
            span = t1 - t0
            starts = [t0 - k * span for k in range(self.config.history, 0, -1)]
            has_prev = [a >= seq.start_us for a in starts]
            sample["has_prev"] = torch.tensor(has_prev)
            if self.stacks:
                empty = np.zeros((self.config.num_bins, h, w), np.float32)
                prev = [
                    self._stack(seq.events(a, a + span), a, a + span, tf) if ok else empty
                    for a, ok in zip(starts, has_prev, strict=True)
                ]
                sample["prev_stacks"] = torch.from_numpy(np.stack(prev))
        return sample
