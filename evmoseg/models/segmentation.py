"""Motion segmentation network: ResNetUNet with temporal attention at its bottleneck.

Input: the motion-compensated stack (1 channel: the paper sums the warped bins) or, without
motion compensation, the raw stack (num_bins channels); with flow, the 2 flow channels are
concatenated after it. The caller keeps the memory: the `hidden` of the last cfg.tam_memory
steps (see `push_memory`).
"""

from __future__ import annotations

from collections.abc import Sequence

from torch import Tensor, nn

from evmoseg.models.config import ModelConfig
from evmoseg.models.outputs import SegmentationOutput
from evmoseg.models.resnet_unet import model_unet
from evmoseg.models.temporal_attention import TemporalAttention


def segmentation_in_channels(cfg: ModelConfig) -> int:
    """Input channels of the segmentation net: 1 (compensated, summed) or num_bins (raw),
    plus 2 with flow."""
    events = 1 if cfg.use_mc else cfg.num_bins
    return events + (2 if cfg.use_flow else 0)


def push_memory(memory: Sequence[Tensor] | None, hidden: Tensor, max_steps: int) -> list[Tensor]:
    """The memory for the next step: the last `max_steps` entries of memory + [hidden], most
    recent last (a new list; gradients are kept, detach `hidden` for truncated backprop)."""
    if max_steps < 1:
        raise ValueError(f"max_steps must be >= 1, got {max_steps}")
    return [*(memory or []), hidden][-max_steps:]


class SegmentationNet(nn.Module):
    """(B, in_channels, H, W) input, memory -> SegmentationOutput: logits (B, 1, H, W) and
    hidden (B, C, ceil(H/s), ceil(W/s)) at the bottleneck (C = 512, s = 32 for 5 stages).

    cfg.tam: temporal attention at the bottleneck (without it the memory is ignored).
    """

    def __init__(self, cfg: ModelConfig, in_channels: int):
        super().__init__()
        tam = TemporalAttention(cfg.bottleneck_channels, cfg.tam_heads) if cfg.tam else None
        self.unet = model_unet(cfg, in_channels, 1, tam)

    def memory_state(self, x: Tensor) -> Tensor:
        """x: (B, in_channels, H, W) -> its `hidden` (B, C, h, w) from the encoder alone: what a
        window contributes to the memory, without the cost of the decoder."""
        return self.unet.encode(x)[-1]

    def forward(self, x: Tensor, memory: Sequence[Tensor] | None = None) -> SegmentationOutput:
        """x: (B, in_channels, H, W); memory: previous steps' `hidden`, each (B, C, h, w),
        most recent last; None or [] at the first window (temporal attention is then skipped)."""
        features = self.unet.encode(x)
        # The hidden state is the encoder bottleneck BF_t before attention: the same kind of
        # features as the query, and no recurrence through the attention output over time.
        hidden = features[-1]
        if self.unet.bottleneck is not None:
            logits = self.unet.decode(features, memory, size=x.shape[-2:])
        else:
            logits = self.unet.decode(features, size=x.shape[-2:])
        return SegmentationOutput(logits=logits, hidden=hidden)
