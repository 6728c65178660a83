"""Networks of the pipeline: depth, pose, optical flow and motion segmentation (with temporal
attention), all on one ResNet-UNet backbone, plus the EV-IMO baselines; typed outputs."""

from evmoseg.models.baselines import ECNNet, EVIMONet
from evmoseg.models.config import ModelConfig, lite_config, paper_config
from evmoseg.models.depth import DepthNet, disparity_to_depth
from evmoseg.models.factory import build_networks, count_parameters
from evmoseg.models.flow import FlowNet
from evmoseg.models.homography import HomographyNet
from evmoseg.models.outputs import (
    DepthOutput,
    FlowOutput,
    HomographyOutput,
    JointOutput,
    PoseOutput,
    SegmentationOutput,
)
from evmoseg.models.pose import PoseHead, PoseNet
from evmoseg.models.resnet_unet import ResNetUNet, crop_to, pad_to_multiple
from evmoseg.models.segmentation import SegmentationNet, push_memory, segmentation_in_channels
from evmoseg.models.temporal_attention import TemporalAttention

__all__ = [
    "DepthNet",
    "DepthOutput",
    "ECNNet",
    "EVIMONet",
    "FlowNet",
    "FlowOutput",
    "HomographyNet",
    "HomographyOutput",
    "JointOutput",
    "ModelConfig",
    "PoseHead",
    "PoseNet",
    "PoseOutput",
    "ResNetUNet",
    "SegmentationNet",
    "SegmentationOutput",
    "TemporalAttention",
    "build_networks",
    "count_parameters",
    "crop_to",
    "disparity_to_depth",
    "lite_config",
    "pad_to_multiple",
    "paper_config",
    "push_memory",
    "segmentation_in_channels",
]
