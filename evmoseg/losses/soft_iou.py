"""Soft Jaccard loss for motion segmentation (not in the paper; off in its recipe).

The split's IoU sums intersections and unions over all windows, so a batch's soft IoU sums
them over all its pixels too: with p = sigma(z) and mask M, 1 - sum(p M) / sum(p + M - p M).
It penalises false positives as much as misses, which the 10x weighted BCE does not.
"""

from __future__ import annotations

from torch import Tensor


def soft_iou_loss(
    logits: Tensor, target: Tensor, valid: Tensor | None = None, eps: float = 1.0
) -> Tensor:
    """Scalar 1 - soft IoU over the batch's (valid) pixels, in [0, 1).

    logits: (B,1,H,W) raw scores; target: (B,1,H,W) mask in [0, 1] (1 = dynamic); valid:
    optional (B,1,H,W) bool. eps (pixels) keeps a batch without objects defined: its loss is
    then sum(p) / (sum(p) + eps), pushing every probability towards 0.
    """
    p = logits.float().sigmoid()
    m = target.float()
    if valid is not None:
        v = valid.float()
        p, m = p * v, m * v
    inter = (p * m).sum()
    union = (p + m - p * m).sum()
    return 1.0 - (inter + eps) / (union + eps)
