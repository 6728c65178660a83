"""Photometric image-reconstruction loss (the paper's L_img) and its validity masks.

Per-pixel error (monodepth2 form): `0.15 * |I - I_hat| + 0.85 * (1 - SSIM(I, I_hat)) / 2`, both
parts averaged over the colour channels, images in [0, 1]. L_img is its mean over the valid set V.
The masks that build V are non-differentiable selections: they are computed from detached values,
so the networks cannot lower the loss by moving pixels out of V.
"""

from __future__ import annotations

import torch
from torch import Tensor
from torch.nn.functional import avg_pool2d, pad

SSIM_C1 = 0.01**2
SSIM_C2 = 0.03**2
L1_WEIGHT = 0.15
SSIM_WEIGHT = 0.85


def ssim(x: Tensor, y: Tensor) -> Tensor:
    """(B,C,H,W) SSIM map of two (B,C,H,W) images in [0, 1].

    Local statistics over 3x3 windows (average pooling, stride 1) of reflection-padded images, with
    C1 = 0.01^2 and C2 = 0.03^2. ssim(x, x) == 1 everywhere.
    """
    x = pad(x, (1, 1, 1, 1), mode="reflect")
    y = pad(y, (1, 1, 1, 1), mode="reflect")
    mu_x = avg_pool2d(x, 3, 1)
    mu_y = avg_pool2d(y, 3, 1)
    sigma_x = avg_pool2d(x * x, 3, 1) - mu_x * mu_x
    sigma_y = avg_pool2d(y * y, 3, 1) - mu_y * mu_y
    sigma_xy = avg_pool2d(x * y, 3, 1) - mu_x * mu_y
    num = (2 * mu_x * mu_y + SSIM_C1) * (2 * sigma_xy + SSIM_C2)
    den = (mu_x * mu_x + mu_y * mu_y + SSIM_C1) * (sigma_x + sigma_y + SSIM_C2)
    return num / den


def photometric_error(target: Tensor, warped: Tensor) -> Tensor:
    """(B,1,H,W) per-pixel error `0.15 * L1 + 0.85 * (1 - SSIM) / 2` of two (B,C,H,W) images.

    Both parts are means over the C channels; the SSIM part is clamped to [0, 1] because rounding
    can push SSIM slightly outside [-1, 1].
    """
    l1 = (target - warped).abs().mean(dim=1, keepdim=True)
    dssim = ((1.0 - ssim(target, warped)) / 2.0).clamp(0.0, 1.0).mean(dim=1, keepdim=True)
    return L1_WEIGHT * l1 + SSIM_WEIGHT * dssim


def masked_mean(values: Tensor, valid: Tensor, weight: Tensor | None = None) -> Tensor:
    """Scalar mean of (B,1,H,W) `values` (times `weight`) over the (B,1,H,W) bool set `valid`.

    The count runs over the whole batch; an empty set gives 0 (still connected to the graph).
    `torch.where` rather than a product, so that NaN/inf at invalid pixels cannot leak in.
    """
    if weight is not None:
        values = values * weight
    total = torch.where(valid, values, torch.zeros_like(values)).sum()
    return total / valid.sum().clamp(min=1)


def erode_mask(valid: Tensor) -> Tensor:
    """(B,1,H,W) bool: the pixels whose whole 3x3 neighbourhood lies in `valid` (B,1,H,W).

    The image border itself does not erode (outside pixels do not count as invalid), matching
    the reflection / replicate padding of the 3x3 operators that this protects: SSIM windows and
    Sobel stencils next to an out-of-view region would otherwise read the warp's zero padding.
    """
    p = pad(valid.to(torch.uint8), (1, 1, 1, 1), value=1).bool()  # the border does not erode
    rows = p[..., :, :-2] & p[..., :, 1:-1] & p[..., :, 2:]
    return rows[..., :-2, :] & rows[..., 1:-1, :] & rows[..., 2:, :]


def image_reconstruction_loss(
    target: Tensor, warped: Tensor, valid: Tensor, weight: Tensor | None = None
) -> Tensor:
    """The paper's L_img: scalar mean of `photometric_error(target, warped)` over the valid set V.

    target, warped: (B,C,H,W) in [0, 1]; valid: (B,1,H,W) bool (V, over the whole batch);
    weight: optional (B,1,H,W) per-pixel factor (e.g. `depth_consistency_weight`), applied inside
    the mean (the normaliser stays |V|, as in SC-SfMLearner). The error of a pixel in V still
    reads its 3x3 SSIM window, so pass an out-of-view mask through `erode_mask` first; pixels two
    or more away from V have no influence at all.
    """
    return masked_mean(photometric_error(target, warped), valid, weight)


def automask(
    target: Tensor,
    source: Tensor,
    warped_error: Tensor,
    noise_std: float = 1e-5,
    generator: torch.Generator | None = None,
) -> Tensor:
    """(B,1,H,W) bool Godard stationary auto-mask: True where warping explains the target better.

    target, source: (B,C,H,W) images at the target and source times; warped_error: (B,1,H,W)
    `photometric_error(target, warped_source)`. A pixel is kept where the warped error is strictly
    below the identity error `photometric_error(target, source)` (a static camera, or an object
    moving with the camera, gives identity error <= warped error and is dropped). Ties (textureless
    regions) are broken by Gaussian noise of `noise_std` added to the identity error, as monodepth2
    does; pass `generator` for a reproducible draw. No gradient flows through the mask.
    """
    with torch.no_grad():
        identity_error = photometric_error(target, source)
        if noise_std > 0:
            noise = torch.randn(
                identity_error.shape,
                generator=generator,
                device=identity_error.device,
                dtype=identity_error.dtype,
            )
            identity_error = identity_error + noise_std * noise
        return warped_error.detach() < identity_error


def depth_consistency_diff(depth_computed: Tensor, depth_projected: Tensor) -> Tensor:
    """(B,1,H,W) Bian's normalised depth inconsistency `|Dc - Dp| / (Dc + Dp)`, in [0, 1].

    depth_computed: depth of each target pixel's 3-D point expressed in the source frame;
    depth_projected: the source depth map sampled where that point projects. Both positive.
    """
    return (depth_computed - depth_projected).abs() / (depth_computed + depth_projected).clamp(
        min=1e-12
    )


def depth_consistency_weight(depth_computed: Tensor, depth_projected: Tensor) -> Tensor:
    """(B,1,H,W) Bian's weight `1 - |Dc - Dp| / (Dc + Dp)`: 1 for equal depths, -> 0 for far apart.

    Detached: the paper treats depth-inconsistent occlusions as a validity criterion, and it has
    no geometry-consistency loss that would stop the depth network from lowering L_img by making
    depths inconsistent on purpose.
    """
    return 1.0 - depth_consistency_diff(depth_computed.detach(), depth_projected.detach())


def depth_consistency_mask(
    depth_computed: Tensor, depth_projected: Tensor, max_diff: float
) -> Tensor:
    """(B,1,H,W) bool: pixels whose Bian inconsistency is at most `max_diff` (a hard-V variant)."""
    with torch.no_grad():
        return depth_consistency_diff(depth_computed, depth_projected) <= max_diff
