"""Building the networks a ModelConfig describes, and counting their parameters."""

from __future__ import annotations

from collections.abc import Mapping

from torch import nn

from evmoseg.models.baselines import ECNNet, EVIMONet
from evmoseg.models.config import ModelConfig
from evmoseg.models.depth import DepthNet
from evmoseg.models.flow import FlowNet
from evmoseg.models.homography import HomographyNet
from evmoseg.models.pose import PoseNet
from evmoseg.models.segmentation import SegmentationNet, segmentation_in_channels


def build_networks(cfg: ModelConfig) -> dict[str, nn.Module]:
    """The networks of `cfg`, by role.

    architecture "ours": "segmentation" always, "depth" and "pose" when cfg.use_mc ("homography"
    instead with cfg.ego_motion "homography"), "flow" when cfg.use_flow (the ablation builds
    only what its segmentation input needs).
    architecture "evimo" / "evimo_ecn": one entry "joint" (EVIMONet / ECNNet) that predicts
    depth, pose and mask together from the raw stack.
    """
    if cfg.architecture == "evimo":
        return {"joint": EVIMONet(cfg)}
    if cfg.architecture == "evimo_ecn":
        return {"joint": ECNNet(cfg)}
    nets: dict[str, nn.Module] = {}
    if cfg.use_mc and cfg.ego_motion == "homography":
        nets["homography"] = HomographyNet(cfg)
    elif cfg.use_mc:
        nets["depth"] = DepthNet(cfg)
        nets["pose"] = PoseNet(cfg)
    if cfg.use_flow:
        nets["flow"] = FlowNet(cfg)
    nets["segmentation"] = SegmentationNet(cfg, segmentation_in_channels(cfg))
    return nets


def count_parameters(
    module: nn.Module | Mapping[str, nn.Module], trainable_only: bool = False
) -> int:
    """Number of parameters of a module or of a dict of modules (a shared one counted once)."""
    modules = module.values() if isinstance(module, Mapping) else [module]
    unique = {id(p): p for m in modules for p in m.parameters()}
    return sum(p.numel() for p in unique.values() if p.requires_grad or not trainable_only)
