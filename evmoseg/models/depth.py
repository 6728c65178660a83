"""Depth network: ResNetUNet on the event frame stack, sigmoid disparity, depth in metres."""

from __future__ import annotations

import torch
from torch import Tensor, nn

from evmoseg.models.config import ModelConfig
from evmoseg.models.outputs import DepthOutput
from evmoseg.models.resnet_unet import model_unet


def disparity_to_depth(disparity: Tensor, min_depth_m: float, max_depth_m: float) -> Tensor:
    """Sigmoid output s in [0, 1] -> depth 1 / (1/max + (1/min - 1/max) * s) in [min, max] m,
    any shape (monodepth2's mapping: uniform in inverse depth)."""
    min_disp = 1.0 / max_depth_m
    max_disp = 1.0 / min_depth_m
    return 1.0 / (min_disp + (max_disp - min_disp) * disparity)


class DepthNet(nn.Module):
    """(B, num_bins, H, W) event frame stack -> DepthOutput with (B, 1, H, W) depth."""

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.min_depth_m = cfg.min_depth_m
        self.max_depth_m = cfg.max_depth_m
        self.unet = model_unet(cfg, cfg.num_bins, 1)

    def forward(self, events: Tensor) -> DepthOutput:
        """events: (B, num_bins, H, W) -> depth and disparity, each (B, 1, H, W)."""
        disparity = torch.sigmoid(self.unet(events))
        depth = disparity_to_depth(disparity, self.min_depth_m, self.max_depth_m)
        return DepthOutput(depth=depth, disparity=disparity)
