"""Baselines of the paper's table 1, trained with our losses: EV-IMO and EV-IMO with an ECN
backbone. Each is one joint network: a compact encoder-decoder whose decoder feeds a depth head
and a motion-mask head, and a camera-pose head on the encoder bottleneck.

Simplified compared to the originals, on purpose (our losses and data protocol replace theirs):
- EV-IMO (Mitrokhin et al., IROS 2019) has a depth encoder-decoder and a separate pose network
  that outputs a mixture of rigid motions with per-pixel mixture probabilities (the masks) and
  per-object 3D translational velocities, at several scales, from a count + average-timestamp
  image. Here: the raw event frame stack as input, one camera pose, one binary motion-mask
  logit map from the depth decoder, no object velocities, one output scale.
- ECN (Ye et al., IROS 2020) keeps a constant width through an "evenly cascaded" encoder-decoder
  whose levels refine features with residual blocks and modulation, and predicts depth, flow
  and egomotion at several scales. Here: the constant width and the residual refinement at each
  level are kept; the feature modulation, the flow head and the multi-scale outputs are not.
Both use the padding of ResNetUNet (inputs of any size) and its bottleneck as the hidden state.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F  # noqa: N812 (the PyTorch convention)
from torch import Tensor, nn

from evmoseg.models.config import ModelConfig
from evmoseg.models.depth import disparity_to_depth
from evmoseg.models.outputs import DepthOutput, JointOutput, PoseOutput, SegmentationOutput
from evmoseg.models.pose import PoseHead
from evmoseg.models.resnet_unet import ENCODER_STRIDE, crop_to, pad_to_multiple

EVIMO_ENCODER = (32, 64, 128, 256, 256)  # widths at strides 2, 4, 8, 16, 32
EVIMO_DECODER = (128, 64, 32, 32, 16)  # widths at strides 16, 8, 4, 2, 1
ECN_WIDTH = 48
ECN_RESIDUALS = 2  # residual blocks per level


def _conv_bn_relu(
    in_channels: int, out_channels: int, kernel: int = 3, stride: int = 1
) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(in_channels, out_channels, kernel, stride, kernel // 2, bias=False),
        nn.BatchNorm2d(out_channels),
        nn.ReLU(inplace=True),
    )


class _Residual(nn.Module):
    """x + conv-BN-ReLU-conv-BN(x), then ReLU: (B, C, h, w) -> (B, C, h, w)."""

    def __init__(self, channels: int):
        super().__init__()
        self.body = nn.Sequential(
            _conv_bn_relu(channels, channels),
            nn.Conv2d(channels, channels, 3, padding=1, bias=False),
            nn.BatchNorm2d(channels),
        )

    def forward(self, x: Tensor) -> Tensor:
        """(B, C, h, w) -> (B, C, h, w)."""
        return F.relu(x + self.body(x))


class _UpConcat(nn.Module):
    """EV-IMO / SfMLearner decoder level: upsample x2, conv, concatenate skip, conv."""

    def __init__(self, in_channels: int, skip_channels: int, out_channels: int):
        super().__init__()
        self.up = _conv_bn_relu(in_channels, out_channels)
        self.merge = _conv_bn_relu(out_channels + skip_channels, out_channels)

    def forward(self, x: Tensor, skip: Tensor | None) -> Tensor:
        """x: (B, C_in, h, w), skip: (B, C_skip, 2h, 2w) or None -> (B, C_out, 2h, 2w)."""
        x = self.up(F.interpolate(x, scale_factor=2.0, mode="nearest"))
        if skip is not None:
            x = torch.cat([x, skip], dim=1)  # (B, C_out + C_skip, 2h, 2w)
        return self.merge(x)


class _UpAddRefine(nn.Module):
    """ECN decoder level at constant width: upsample x2, add skip, residual refinement."""

    def __init__(self, width: int, residuals: int):
        super().__init__()
        self.refine = nn.Sequential(*(_Residual(width) for _ in range(residuals)))

    def forward(self, x: Tensor, skip: Tensor | None) -> Tensor:
        """x: (B, C, h, w), skip: (B, C, 2h, 2w) or None -> (B, C, 2h, 2w)."""
        x = F.interpolate(x, scale_factor=2.0, mode="bilinear", align_corners=False)
        return self.refine(x if skip is None else x + skip)


class _JointSfMNet(nn.Module):
    """Shared structure of the baselines: five stride-2 encoder levels (strides 2 ... 32), five
    decoder levels (x, skip) -> x back to stride 1, depth and mask heads on the decoder, pose
    head on the bottleneck. (B, num_bins, H, W) -> JointOutput."""

    def __init__(
        self,
        cfg: ModelConfig,
        encoder: Sequence[nn.Module],
        decoder: Sequence[nn.Module],
        bottleneck_channels: int,
        decoder_channels: int,
    ):
        super().__init__()
        if len(encoder) != 5 or len(decoder) != 5:
            raise ValueError("the joint baselines need 5 encoder and 5 decoder levels")
        self.min_depth_m = cfg.min_depth_m
        self.max_depth_m = cfg.max_depth_m
        self.encoder = nn.ModuleList(encoder)
        self.decoder = nn.ModuleList(decoder)
        self.depth_head = nn.Conv2d(decoder_channels, 1, 3, padding=1)
        self.mask_head = nn.Conv2d(decoder_channels, 1, 3, padding=1)
        self.pose_head = PoseHead(bottleneck_channels, cfg.pose_scale, cfg.pose_translation_scale)

    def forward(self, events: Tensor) -> JointOutput:
        """events: (B, num_bins, H, W) -> depth (B, 1, H, W) m, xi (B, 6), mask logits
        (B, 1, H, W) and hidden (B, C, ceil(H/32), ceil(W/32))."""
        size = events.shape[-2:]
        x = pad_to_multiple(events, ENCODER_STRIDE)
        features = []
        for level in self.encoder:
            x = level(x)
            features.append(x)  # strides 2, 4, 8, 16, 32
        hidden = features[-1]
        skips = [*features[-2::-1], None]  # strides 16, 8, 4, 2, none at 1
        for level, skip in zip(self.decoder, skips, strict=True):
            x = level(x, skip)
        disparity = torch.sigmoid(crop_to(self.depth_head(x), size))
        depth = disparity_to_depth(disparity, self.min_depth_m, self.max_depth_m)
        return JointOutput(
            depth=DepthOutput(depth=depth, disparity=disparity),
            pose=PoseOutput(xi=self.pose_head(hidden)),
            segmentation=SegmentationOutput(logits=crop_to(self.mask_head(x), size), hidden=hidden),
        )


class EVIMONet(_JointSfMNet):
    """EV-IMO-style joint network (SfMLearner-like encoder-decoder, 3.5M parameters at 10 bins):
    (B, num_bins, H, W) -> JointOutput. Encoder levels: stride-2 conv then conv, kernels
    7, 5, 3, 3, 3 (large early kernels gather the sparse events)."""

    def __init__(self, cfg: ModelConfig):
        kernels = (7, 5, 3, 3, 3)
        inputs = (cfg.num_bins, *EVIMO_ENCODER[:-1])
        encoder = [
            nn.Sequential(_conv_bn_relu(i, o, k, stride=2), _conv_bn_relu(o, o, k))
            for i, o, k in zip(inputs, EVIMO_ENCODER, kernels, strict=True)
        ]
        dec_inputs = (EVIMO_ENCODER[-1], *EVIMO_DECODER[:-1])
        skips = (*EVIMO_ENCODER[-2::-1], 0)
        decoder = [
            _UpConcat(i, s, o) for i, s, o in zip(dec_inputs, skips, EVIMO_DECODER, strict=True)
        ]
        super().__init__(cfg, encoder, decoder, EVIMO_ENCODER[-1], EVIMO_DECODER[-1])


class ECNNet(_JointSfMNet):
    """EV-IMO with an ECN backbone: every level at the constant width ECN_WIDTH, refined by
    ECN_RESIDUALS residual blocks, skips added (not concatenated) in the decoder:
    (B, num_bins, H, W) -> JointOutput."""

    def __init__(self, cfg: ModelConfig):
        w, r = ECN_WIDTH, ECN_RESIDUALS
        encoder = [
            nn.Sequential(
                _conv_bn_relu(cfg.num_bins if level == 0 else w, w, stride=2),
                *(_Residual(w) for _ in range(r)),
            )
            for level in range(5)
        ]
        decoder = [_UpAddRefine(w, r) for _ in range(5)]
        super().__init__(cfg, encoder, decoder, w, w)
