"""Typed network outputs: one dataclass per prediction, shapes and units in the field docs."""

from __future__ import annotations

from dataclasses import dataclass

from torch import Tensor


@dataclass(frozen=True)
class DepthOutput:
    """depth: (B, 1, H, W) metres, within [min_depth_m, max_depth_m].
    disparity: (B, 1, H, W) the sigmoid output in (0, 1) that the depth is computed from."""

    depth: Tensor
    disparity: Tensor


@dataclass(frozen=True)
class PoseOutput:
    """xi: (B, 6) camera motion over the window, rotation first (axis-angle, rad) then
    translation (m); the frame convention is the one of the geometry layer that consumes it.
    T: (B, 4, 4) the same motion as a matrix, where a caller has computed it (the networks
    return xi only)."""

    xi: Tensor
    T: Tensor | None = None


@dataclass(frozen=True)
class HomographyOutput:
    """offsets: (B, 4, 2) pixel displacements (du, dv) of the image corners top-left, top-right,
    bottom-right, bottom-left over the window, t1 -> t0 (`geometry.homography_from_corners`)."""

    offsets: Tensor


@dataclass(frozen=True)
class FlowOutput:
    """flow: (B, 2, H, W) optical flow in pixels, channel 0 = x (columns), 1 = y (rows)."""

    flow: Tensor


@dataclass(frozen=True)
class SegmentationOutput:
    """logits: (B, 1, H, W) moving-object logits (sigmoid gives the probability of "moving").
    hidden: (B, C, h, w) bottleneck features of this step (before temporal attention): the
    memory entry for the next step."""

    logits: Tensor
    hidden: Tensor


@dataclass(frozen=True)
class JointOutput:
    """All predictions of a joint baseline network (EV-IMO style) for one window."""

    depth: DepthOutput
    pose: PoseOutput
    segmentation: SegmentationOutput
