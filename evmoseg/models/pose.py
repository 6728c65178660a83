"""Pose network: the ResNetUNet encoder on the event frame stack, then a global pooled head."""

from __future__ import annotations

import torch
from torch import Tensor, nn

from evmoseg.models.config import ModelConfig
from evmoseg.models.outputs import PoseOutput
from evmoseg.models.resnet_unet import ResNetUNet


class PoseHead(nn.Module):
    """(B, C, h, w) features -> (B, 6) axis-angle rotation then translation.

    Global average pooling, a 1x1 conv to 6 values, times `scale` (~0.01) so that training starts
    near the identity motion; the translation by `translation_scale` (None: `scale`) instead, as
    a car moves ~1 m per window: at 0.01 the head would need raw outputs near 100.
    """

    def __init__(self, in_channels: int, scale: float, translation_scale: float | None = None):
        super().__init__()
        t_scale = scale if translation_scale is None else translation_scale
        self.register_buffer("scale", torch.tensor([scale] * 3 + [t_scale] * 3), persistent=False)
        self.pool = nn.AdaptiveAvgPool2d(1)
        self.conv = nn.Conv2d(in_channels, 6, 1)

    def forward(self, features: Tensor) -> Tensor:
        """(B, C, h, w) -> (B, 6)."""
        return self.conv(self.pool(features)).flatten(1) * self.scale  # (B, 6, 1, 1) -> (B, 6)


class PoseNet(nn.Module):
    """(B, num_bins, H, W) event frame stack -> PoseOutput with xi (B, 6) (T is left None: the
    exponential map belongs to the geometry layer). xi is the camera motion over the window,
    the paper's P_e from t1 to t0."""

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.backbone = ResNetUNet(
            cfg.num_bins,
            None,
            encoder=cfg.encoder,
            encoder_weights=cfg.encoder_weights,
            stages=cfg.encoder_stages,
            encoder_only=True,
        )
        self.head = PoseHead(
            self.backbone.encoder_channels[-1], cfg.pose_scale, cfg.pose_translation_scale
        )

    def forward(self, events: Tensor) -> PoseOutput:
        """events: (B, num_bins, H, W) -> xi (B, 6)."""
        return PoseOutput(xi=self.head(self.backbone.encode(events)[-1]))
