"""MotionSegmenter: a stream of event windows in, a moving-object mask (and depth, pose, flow) per
window out, with the temporal-attention memory kept across windows.

`predict_window` is the one forward pass of the method, shared by training and inference:
depth D and pose P_e from the stack S, ego-motion compensation S_mc (the paper's Eq. 2, bins
summed; a model with `ego_motion: homography` warps by its corner homography instead, the
paper's EV-IMO variant), optical flow F_e, and the segmentation net on [S_mc, F_e] with the
previous windows' bottleneck features as memory. Oracle inputs (GT depth + pose, GT flow)
replace the predictions for upper-bound studies.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor, nn

from evmoseg.checkpoint import (
    DEFAULT_MASK_THRESHOLD,
    checkpoint_mask_threshold,
    checkpoint_model_config,
    load_checkpoint,
    load_state,
)
from evmoseg.errors import EvmosegError
from evmoseg.events.array import Events, rescale
from evmoseg.events.frame_stack import count_factor, event_frame_stack
from evmoseg.geometry import (
    ego_motion_compensate,
    exp_se3,
    homography_compensate,
    log_se3,
    scale_intrinsics,
)
from evmoseg.models import ModelConfig, build_networks, push_memory
from evmoseg.pose_refinement import refine_pose
from evmoseg.segmentation.config import PoseRefinementConfig

log = logging.getLogger(__name__)


@dataclass
class Oracle:
    """Ground truth that replaces predictions: depth (B,1,H,W) m and T_t0_t1 (B,4,4) for the
    motion compensation, flow (B,2,H,W) px for the flow input. Any field may be None."""

    depth: Tensor | None = None
    T_t0_t1: Tensor | None = None
    flow: Tensor | None = None


@dataclass
class WindowPrediction:
    """Outputs of one forward pass (B = batch): depth (B,1,H,W) m, xi (B,6) log of T_t0_t1
    (rotation first), flow (B,2,H,W) px, seg_input (B,C,H,W), logits (B,1,H,W), hidden (memory
    entry of this step), offsets (B,4,2) px corner displacements of a homography model.
    depth / xi / flow / offsets are None where the configuration has no such net."""

    depth: Tensor | None
    xi: Tensor | None
    flow: Tensor | None
    seg_input: Tensor
    logits: Tensor
    hidden: Tensor
    offsets: Tensor | None = None


@dataclass
class SegmentationInput:
    """What the segmentation net sees for a batch of windows, and the predictions it came from:
    seg_input (B,C,H,W) = [S_mc or S, F_e]; depth / xi / flow / offsets as in WindowPrediction."""

    seg_input: Tensor
    depth: Tensor | None = None
    xi: Tensor | None = None
    flow: Tensor | None = None
    offsets: Tensor | None = None


def segmentation_input(
    nets: Mapping[str, nn.Module],
    cfg: ModelConfig,
    stack: Tensor,
    K: Tensor,
    oracle: Oracle | None = None,
) -> SegmentationInput:
    """The method's steps before the segmentation net (not for the joint EV-IMO baselines):
    motion compensation and flow on a batch of windows, stack (B,Nb,H,W), K (B,3,3)."""
    oracle = oracle or Oracle()
    depth = xi = flow = offsets = None
    parts = []
    gt_motion = oracle.depth is not None and oracle.T_t0_t1 is not None
    if cfg.use_mc and cfg.ego_motion == "homography" and not gt_motion:
        offsets = nets["homography"](stack).offsets
        bins, _ = homography_compensate(stack, offsets, *stack.shape[-2:])
        parts.append(bins.sum(dim=1, keepdim=True))
    elif cfg.use_mc:
        depth = oracle.depth if oracle.depth is not None else nets["depth"](stack).depth
        xi = log_se3(oracle.T_t0_t1) if oracle.T_t0_t1 is not None else nets["pose"](stack, K).xi
        bins, _ = ego_motion_compensate(stack, depth, xi, K)
        parts.append(bins.sum(dim=1, keepdim=True))  # S_mc: the paper sums the warped bins
    else:
        parts.append(stack)
    if cfg.use_flow:
        flow = oracle.flow if oracle.flow is not None else nets["flow"](stack).flow
        parts.append(flow)
    return SegmentationInput(torch.cat(parts, dim=1), depth, xi, flow, offsets)


def predict_window(
    nets: Mapping[str, nn.Module],
    cfg: ModelConfig,
    stack: Tensor,
    K: Tensor,
    memory: Sequence[Tensor] | None = None,
    oracle: Oracle | None = None,
) -> WindowPrediction:
    """The method's forward pass on a batch of windows: stack (B,Nb,H,W), K (B,3,3)."""
    if "joint" in nets:  # EV-IMO baselines: depth, pose and mask from one network
        out = nets["joint"](stack)
        seg = out.segmentation
        return WindowPrediction(out.depth.depth, out.pose.xi, None, stack, seg.logits, seg.hidden)
    x = segmentation_input(nets, cfg, stack, K, oracle)
    seg = nets["segmentation"](x.seg_input, memory)
    return WindowPrediction(x.depth, x.xi, x.flow, x.seg_input, seg.logits, seg.hidden, x.offsets)


@dataclass
class PreparedWindow:
    """A window's work that does not depend on the temporal memory (`MotionSegmenter.prepare`):
    stack (1,Nb,h,w) at the model resolution, inputs what the segmentation net will see (None
    for the joint EV-IMO baselines, which take the stack), gt_motion whether an oracle gave the
    motion (then it is not refined)."""

    t0_us: int
    t1_us: int
    num_events: int
    stack: Tensor
    inputs: SegmentationInput | None
    gt_motion: bool


@dataclass
class WindowResult:
    """One window's outputs in the sensor (camRect0) view, numpy: mask_prob (H,W) in [0,1],
    mask (H,W) bool moving (mask_prob at or above the segmenter's threshold),
    T_t0_t1 (4,4) predicted camera motion over the window (refined if the segmenter refines),
    depth (h,w) m at model resolution, flow (H,W,2) px at sensor resolution (None without a flow
    net); with `keep_inputs`, stack (Nb,h,w) the event frame stack and seg_input (C,h,w) what the
    segmentation net saw (S_mc first when the model compensates), both at model resolution."""

    t0_us: int
    t1_us: int
    mask_prob: np.ndarray
    mask: np.ndarray
    T_t0_t1: np.ndarray | None
    depth: np.ndarray | None
    flow: np.ndarray | None
    num_events: int
    stack: np.ndarray | None = None
    seg_input: np.ndarray | None = None


class MotionSegmenter:
    """Feed windows in time order; the temporal-attention memory is kept until `reset()`.

    Windows are binned at the model resolution (event coordinates scaled, none lost) and the
    mask is resized back to the sensor resolution. `mask_threshold` turns the probability into
    the mask (a checkpoint stores the one its validation split scored best). With
    `pose_refinement`, the reported window motion is the pose net's refined by contrast
    maximisation on the pixels the mask calls static (`evmoseg.pose_refinement`); the
    segmentation net's input keeps the net's own pose, which it was trained with. `step` does
    a window's two halves, `prepare` and `finish`, one after the other; a driver may prepare
    the next window while it finishes this one (`evmoseg.lookahead`).
    """

    def __init__(
        self,
        nets: Mapping[str, nn.Module],
        cfg: ModelConfig,
        K_sensor: np.ndarray,
        sensor_resolution: tuple[int, int],
        model_resolution: tuple[int, int] | None = None,
        device: str | torch.device = "cpu",
        mask_threshold: float = DEFAULT_MASK_THRESHOLD,
        pose_refinement: PoseRefinementConfig | None = None,
    ):
        if not 0.0 < mask_threshold < 1.0:
            raise EvmosegError(f"mask_threshold must lie in (0, 1), got {mask_threshold}")
        self.cfg, self.device = cfg, torch.device(device)
        self.mask_threshold = mask_threshold
        self.pose_refinement = pose_refinement
        # channels-last: the convolutions' faster layout (1.3x the networks on one CPU core)
        self.nets = {
            k: v.to(self.device, memory_format=torch.channels_last).eval() for k, v in nets.items()
        }
        self.sensor_resolution = tuple(sensor_resolution)
        self.model_resolution = tuple(model_resolution or sensor_resolution)
        (W, H), (w, h) = self.sensor_resolution, self.model_resolution
        self.sx, self.sy = w / W, h / H
        K = torch.from_numpy(np.asarray(K_sensor, np.float64))[None]
        self.K = scale_intrinsics(K, self.sx, self.sy).float().to(self.device)
        self.memory: list[Tensor] = []

    @classmethod
    def from_checkpoint(
        cls,
        path: str | Path,
        K_sensor: np.ndarray,
        sensor_resolution: tuple[int, int],
        device: str | torch.device = "cpu",
        tam_memory: int | None = None,
        mask_threshold: float | None = None,
        pose_refinement: PoseRefinementConfig | None = None,
    ) -> MotionSegmenter:
        """Rebuild the networks from a checkpoint's own model config and load their weights;
        tam_memory and mask_threshold default to the checkpoint's (0.5 for old checkpoints)."""
        ckpt = load_checkpoint(path)
        cfg = checkpoint_model_config(ckpt, path)
        if tam_memory is not None:
            cfg = cfg.model_copy(update={"tam_memory": tam_memory})
        nets = build_networks(cfg)
        for name, net in nets.items():
            if name not in ckpt["nets"]:
                raise EvmosegError(f"{path}: checkpoint has no {name!r} network")
            load_state(net, ckpt["nets"][name], name, path)
        untrained = sorted(set(nets) - set(ckpt.get("trained_nets", nets)))
        if untrained:
            log.warning("%s: the %s network(s) were never trained", path, ", ".join(untrained))
        resolution = ckpt.get("resolution") or sensor_resolution
        if mask_threshold is None:
            mask_threshold = checkpoint_mask_threshold(ckpt)
        return cls(
            nets,
            cfg,
            K_sensor,
            sensor_resolution,
            tuple(resolution),
            device,
            mask_threshold,
            pose_refinement,
        )

    def reset(self) -> None:
        """Forget the memory (call between sequences)."""
        self.memory = []

    def stack(self, events: Events, t0_us: int, t1_us: int) -> Tensor:
        """(1, Nb, h, w) event frame stack of the window at the model resolution."""
        w, h = self.model_resolution
        ev = rescale(events, self.sx, self.sy, w, h)
        s = event_frame_stack(ev, t0_us, t1_us, self.cfg.num_bins, h, w)
        if self.cfg.counts is not None:
            s *= count_factor(self.sx, self.sy, *self.cfg.counts)
        stack = torch.from_numpy(s)[None].to(self.device)
        return stack.contiguous(memory_format=torch.channels_last)

    @torch.no_grad()
    def prepare(
        self, events: Events, t0_us: int, t1_us: int, oracle: Oracle | None = None
    ) -> PreparedWindow:
        """A window's stack and the networks before the segmentation net (depth, pose, flow and
        the motion compensation): independent of the memory, so the next window can be
        prepared while this one is finished."""
        stack = self.stack(events, t0_us, t1_us)
        inputs = None
        if "joint" not in self.nets:
            inputs = segmentation_input(self.nets, self.cfg, stack, self.K, oracle)
        gt_motion = oracle is not None and oracle.T_t0_t1 is not None
        return PreparedWindow(t0_us, t1_us, int(events["t"].size), stack, inputs, gt_motion)

    @torch.no_grad()
    def finish(
        self, window: PreparedWindow, keep_inputs: bool = False, refine_motion: bool = True
    ) -> WindowResult:
        """The segmentation net on a prepared window with the memory of the windows before it
        (which it then joins), the refined motion and the outputs at the sensor resolution.
        refine_motion=False reports the net's own motion (for rebuilding the memory)."""
        stack, x = window.stack, window.inputs
        if x is None:
            pred = predict_window(self.nets, self.cfg, stack, self.K, self.memory)
        else:
            seg = self.nets["segmentation"](x.seg_input, self.memory)
            pred = WindowPrediction(
                x.depth, x.xi, x.flow, x.seg_input, seg.logits, seg.hidden, x.offsets
            )
        if not torch.isfinite(pred.logits).all():
            raise EvmosegError(
                f"non-finite network output in the window ending at {window.t1_us} us"
            )
        self.memory = push_memory(self.memory, pred.hidden, self.cfg.tam_memory)
        W, H = self.sensor_resolution
        prob = torch.sigmoid(
            F.interpolate(pred.logits, (H, W), mode="bilinear", align_corners=False)
        )
        flow = None
        if pred.flow is not None:
            f = F.interpolate(pred.flow, (H, W), mode="bilinear", align_corners=False)[0]
            f = f / torch.tensor([self.sx, self.sy], device=f.device)[:, None, None]
            flow = f.permute(1, 2, 0).cpu().numpy()
        xi = pred.xi
        refine = self.pose_refinement if refine_motion and not window.gt_motion else None
        if refine is not None and xi is not None and pred.depth is not None:
            moving = torch.sigmoid(pred.logits) >= self.mask_threshold
            xi = refine_pose(stack, pred.depth, xi, self.K, moving, refine)
        T = exp_se3(xi.double())[0].cpu().numpy() if xi is not None else None
        depth = pred.depth[0, 0].cpu().numpy() if pred.depth is not None else None
        prob = prob[0, 0].cpu().numpy()
        result = WindowResult(
            window.t0_us,
            window.t1_us,
            prob,
            prob >= self.mask_threshold,
            T,
            depth,
            flow,
            window.num_events,
        )
        if keep_inputs:
            result.stack = stack[0].cpu().numpy()
            result.seg_input = pred.seg_input[0].cpu().numpy()
        return result

    def step(
        self,
        events: Events,
        t0_us: int,
        t1_us: int,
        oracle: Oracle | None = None,
        keep_inputs: bool = False,
        refine_motion: bool = True,
    ) -> WindowResult:
        """Process one window (any number of events, including none): `prepare`, then
        `finish`."""
        return self.finish(self.prepare(events, t0_us, t1_us, oracle), keep_inputs, refine_motion)
