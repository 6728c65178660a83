"""Homography network (the paper's EV-IMO variant of the motion compensation): the depth
network's ResNet-UNet, regressing the displacements of the four image corners."""

from __future__ import annotations

from torch import Tensor, nn

from evmoseg.models.config import ModelConfig
from evmoseg.models.outputs import HomographyOutput
from evmoseg.models.resnet_unet import model_unet


class HomographyNet(nn.Module):
    """(B, num_bins, H, W) event frame stack -> HomographyOutput with offsets (B, 4, 2) px.

    The U-Net predicts 8 channels per pixel (du, dv of the corners top-left, top-right,
    bottom-right, bottom-left); their image mean times `homography_scale` are the offsets of the
    window's motion t1 -> t0 (`evmoseg.geometry.homography_from_corners`). The head starts at
    zero, so training starts from the identity warp.
    """

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.scale = cfg.homography_scale
        self.unet = model_unet(cfg, cfg.num_bins, 8)
        nn.init.zeros_(self.unet.head.weight)
        nn.init.zeros_(self.unet.head.bias)

    def forward(self, events: Tensor) -> HomographyOutput:
        """events: (B, num_bins, H, W) -> offsets (B, 4, 2) in pixels of this resolution."""
        votes = self.unet(events)  # (B, 8, H, W)
        return HomographyOutput(offsets=votes.mean(dim=(2, 3)).view(-1, 4, 2) * self.scale)
