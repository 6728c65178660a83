"""Optical flow network: ResNetUNet on the event frame stack, 2 channels in pixels."""

from __future__ import annotations

from torch import Tensor, nn

from evmoseg.models.config import ModelConfig
from evmoseg.models.outputs import FlowOutput
from evmoseg.models.resnet_unet import model_unet


class FlowNet(nn.Module):
    """(B, num_bins, H, W) event frame stack -> FlowOutput with (B, 2, H, W) flow in pixels.

    The head is linear (no tanh) scaled by cfg.flow_scale pixels per unit, so that the
    initial outputs of order one already cover typical displacements.
    """

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.flow_scale = cfg.flow_scale
        self.unet = model_unet(cfg, cfg.num_bins, 2)

    def forward(self, events: Tensor) -> FlowOutput:
        """events: (B, num_bins, H, W) -> flow (B, 2, H, W) px."""
        return FlowOutput(flow=self.unet(events) * self.flow_scale)
