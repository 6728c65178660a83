"""Config of the networks: encoder size, decoder widths, output ranges and the ablation switches.

The switches follow the paper's ablation (table 4): the baseline network on raw events
(`use_mc=False, use_flow=False, tam=False`), +MC, +MC+OF and the full model +MC+OF+TAM.
`architecture` picks the networks of table 1: ours, or one of the EV-IMO baselines, which
predict depth, pose and mask jointly from the raw event stack and ignore the three switches.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from evmoseg.config import Config

# Widths of the stage outputs of resnet18 and resnet34 (basic-block ResNets), strides 2 ... 32.
STAGE_CHANNELS = (64, 64, 128, 256, 512)


class ModelConfig(Config):
    """encoder: torchvision ResNet of every network ("resnet34" in the paper).
    encoder_stages: ResNet stages used (5: bottleneck at stride 32; 3: truncated after layer2).
    decoder_channels: widths of the U-Net decoder blocks (one per stage), coarse to fine.
    encoder_weights: a local .pth state_dict of a torchvision ResNet (None: random init).
    num_bins: channels of the input event frame stack.
    min_depth_m, max_depth_m: range of the depth head.
    pose_scale: factor on the raw pose output, so that training starts near identity;
    pose_translation_scale: the factor on its translation instead (None: pose_scale).
    pose_head: "pool" (pooled encoder features) or "rays" (features mixed with their viewing
    rays from the intrinsics before pooling; ours, not the paper's).
    flow_scale: pixels per unit of the (linear) flow head output.
    ego_motion: how the motion compensation models the camera motion: "depth_pose" (depth and
    6DoF pose networks, the paper's Eq. 2) or "homography" (one network regressing the four
    corner displacements: the paper's EV-IMO variant, for data without background depth);
    homography_scale: pixels per unit of its output.
    tam, tam_heads, tam_memory: temporal attention at the segmentation bottleneck, its heads and
    the number of previous steps the caller keeps as memory at inference.
    use_mc, use_flow: segmentation input is the motion-compensated stack (else the raw one), and
    the predicted flow is concatenated to it.
    counts_at_scale, counts_exponent: model pixels per sensor pixel (linear) at which the
    networks learned their event counts, and the power of the scale ratio that rescales the
    counts of a stack binned at another scale (`evmoseg.events.frame_stack.count_factor`), so
    that a sensor of another resolution feeds the networks counts of the training range; the
    exponent was chosen on validation drives seen at 160x120 and 640x480
    (docs/CONFIGURATION.md#sensor-resolution). counts_at_scale None: raw counts."""

    encoder: Literal["resnet34", "resnet18"] = "resnet34"
    encoder_stages: int = Field(5, ge=3, le=5)
    decoder_channels: tuple[int, ...] = (256, 128, 64, 32, 16)
    encoder_weights: str | None = None
    num_bins: int = Field(10, ge=1)
    min_depth_m: float = Field(1.0, gt=0)
    max_depth_m: float = Field(100.0, gt=0)
    pose_scale: float = Field(0.01, gt=0)
    pose_translation_scale: float | None = Field(None, gt=0)
    pose_head: Literal["pool", "rays"] = "pool"
    flow_scale: float = Field(20.0, gt=0)
    ego_motion: Literal["depth_pose", "homography"] = "depth_pose"
    homography_scale: float = Field(10.0, gt=0)
    tam: bool = True
    tam_heads: int = Field(4, ge=1)
    tam_memory: int = Field(1, ge=1)
    use_mc: bool = True
    use_flow: bool = True
    counts_at_scale: float | None = Field(None, gt=0)
    counts_exponent: float = Field(1.33, ge=0)
    architecture: Literal["ours", "evimo", "evimo_ecn"] = "ours"

    @model_validator(mode="after")
    def _check(self) -> ModelConfig:
        if len(self.decoder_channels) != self.encoder_stages or min(self.decoder_channels) < 1:
            raise ValueError(
                f"need {self.encoder_stages} positive decoder widths (one per encoder stage), "
                f"got {self.decoder_channels}"
            )
        if self.bottleneck_channels % self.tam_heads:
            raise ValueError(
                f"tam_heads={self.tam_heads} must divide {self.bottleneck_channels} channels"
            )
        if self.max_depth_m <= self.min_depth_m:
            raise ValueError(
                f"max_depth_m ({self.max_depth_m}) must exceed min_depth_m ({self.min_depth_m})"
            )
        return self

    @property
    def counts(self) -> tuple[float, float] | None:
        """(counts_at_scale, counts_exponent), or None for raw counts."""
        if self.counts_at_scale is None:
            return None
        return self.counts_at_scale, self.counts_exponent

    @property
    def bottleneck_channels(self) -> int:
        """Channels of the encoder bottleneck (the temporal-attention features)."""
        return STAGE_CHANNELS[self.encoder_stages - 1]


def paper_config() -> ModelConfig:
    """The paper's networks: ResNet34 encoders, U-Net decoders (256, 128, 64, 32, 16)."""
    return ModelConfig(encoder="resnet34", decoder_channels=(256, 128, 64, 32, 16))


def lite_config() -> ModelConfig:
    """The shipped CPU variant: ResNet18 encoders truncated after layer2 (bottleneck at stride 8,
    128 channels), decoders (64, 32, 16); the four networks have ~3.6 M parameters (~15 MB)."""
    return ModelConfig(encoder="resnet18", encoder_stages=3, decoder_channels=(64, 32, 16))
