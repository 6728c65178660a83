"""Differentiable backward warps: bilinear sampling, rigid flow, ego-motion compensation (Eq. 1, 2).

Every warp here is a BACKWARD (inverse) warp: for each output (target) pixel p we compute where it
lies in the source image, p_src, and bilinearly sample the source there. Coordinates are pixels
(u = column, v = row, integers at pixel centres, see `camera`); they are normalised by (W - 1)
for `grid_sample` with `align_corners=True`, so an identity warp returns its input (to rounding).

Ego-motion compensation (paper Eq. 1/2). The window [t0, t1) is split into Nb bins; the stack is
compensated to t1. xi = (w, v) is the log (`se3` decoupled convention) of the total pose change
P_e = T_t0_t1, which maps points from the camera at t1 to the camera at t0. Bin b uses the partial
pose P_e(b) = exp_se3(alpha_b xi), alpha_b = 1 - (b + 0.5)/Nb (`bin_fractions`), and

    p(b) ~ K P_e(b) D(p_mc) K^-1 p_mc

is where the compensated pixel p_mc is found in bin b; the bin is sampled there. Summing the
returned bins over b gives S_mc. The same functions compensate the REVERSED window to t0: pass the
reversed stack (its bin b is original bin Nb - 1 - b, polarities flipped), the depth at t0 and the
t0 -> t1 pose change xi_rev = log of T_t1_t0 (`inverse_xi(xi)`, or the pose network's prediction
on the reversed stack).
"""

from __future__ import annotations

import torch
from kornia.geometry.transform import get_perspective_transform
from torch import Tensor
from torch.nn.functional import grid_sample

from evmoseg.geometry.camera import Z_EPS, backproject, pixel_grid, project, transform_points
from evmoseg.geometry.se3 import bin_fractions, interpolate_pose, so3_exp, so3_log

# Coordinates this far outside the pixel-centre range still count as inside (rounding slack).
_INSIDE_TOL_PX = 1e-3


def sample(image: Tensor, coords: Tensor) -> tuple[Tensor, Tensor]:
    """Bilinear backward warp: image sampled at pixel coordinates, zeros outside.

    Args:
        image: (B, C, H, W) source image.
        coords: (B, 2, H_out, W_out) source pixel coordinates (u, v) of each output pixel.

    Returns:
        sampled: (B, C, H_out, W_out); within one pixel outside the image the zero padding is
            blended in bilinearly, further out it is 0.
        valid: (B, 1, H_out, W_out) bool, coords inside [0, W - 1] x [0, H - 1] (to within
            1e-3 px).
    """
    _, _, H, W = image.shape
    coords = coords.to(image.dtype)
    u, v = coords[:, :1], coords[:, 1:]
    # align_corners=True puts -1 / +1 on the centres of the first / last pixel: divide by (W - 1).
    grid = torch.cat((2.0 * u / max(W - 1, 1) - 1.0, 2.0 * v / max(H - 1, 1) - 1.0), 1)
    sampled = grid_sample(
        image, grid.permute(0, 2, 3, 1), mode="bilinear", padding_mode="zeros", align_corners=True
    )
    # The tolerance keeps border pixels of an identity warp valid despite rounding (K K^-1 p).
    tol = _INSIDE_TOL_PX
    valid = (u >= -tol) & (u <= W - 1 + tol) & (v >= -tol) & (v <= H - 1 + tol)
    return sampled, valid


def warp_by_flow(image: Tensor, flow: Tensor) -> tuple[Tensor, Tensor]:
    """Backward warp by a flow: output(p) = image(p + flow(p)).

    Args:
        image: (B, C, H, W) source image.
        flow: (B, 2, H, W) displacement (du, dv) in pixels from each target pixel to its source.

    Returns:
        (sampled (B, C, H, W), valid (B, 1, H, W) bool), as `sample`.
    """
    _, _, H, W = flow.shape
    return sample(image, pixel_grid(H, W, flow.device, flow.dtype) + flow)


def rigid_coords(depth: Tensor, T_src_tgt: Tensor, K: Tensor) -> tuple[Tensor, Tensor]:
    """Source pixel of every target pixel under a rigid motion: p_src ~ K T_src_tgt D(p) K^-1 p.

    Args:
        depth: (B, 1, H, W) z-depth of the TARGET view, metres.
        T_src_tgt: (B, 4, 4) maps points from the tgt camera frame to the src camera frame.
        K: (B, 3, 3) intrinsics (the same camera in both views).

    Returns:
        coords: (B, 2, H, W) source pixel coordinates (u, v).
        in_front: (B, 1, H, W) bool, the point lies in front of the source camera (z > Z_EPS).
    """
    points_src = transform_points(T_src_tgt, backproject(depth, K))
    coords, z = project(points_src, K)
    return coords, z > Z_EPS


def rigid_flow(depth: Tensor, T_src_tgt: Tensor, K: Tensor) -> Tensor:
    """(B, 2, H, W) rigid optical flow p_src - p from the target view to the source view, pixels.

    Args as `rigid_coords`. With depth at t1 and T_src_tgt = T_t0_t1 = exp_se3(xi) this is the
    paper's rigid flow F_rig from t1 to t0. Sign: a camera that moves by +c along its x axis from
    src to tgt has T_src_tgt translation (+c, 0, 0) and flow u = +fx c / Z (the scene slides left
    as the camera moves right, so seen from tgt its source lies to the right).
    Pixels behind the source camera get finite but meaningless flow (see `rigid_coords`).
    """
    coords, _ = rigid_coords(depth, T_src_tgt, K)
    _, _, H, W = depth.shape
    return coords - pixel_grid(H, W, depth.device, coords.dtype)


def warp_image_rigid(
    image: Tensor, depth_tgt: Tensor, T_src_tgt: Tensor, K: Tensor
) -> tuple[Tensor, Tensor]:
    """The supplementary's F_warp: the source image inverse-warped into the target view.

    Args:
        image: (B, C, H, W) source image.
        depth_tgt: (B, 1, H, W) z-depth of the target view, metres.
        T_src_tgt: (B, 4, 4) maps points from the tgt camera frame to the src camera frame.
        K: (B, 3, 3) intrinsics.

    Returns:
        warped: (B, C, H, W), zero where the point falls behind the source camera.
        valid: (B, 1, H, W) bool, inside the source image and in front of the source camera.

    The paper's pair: I_fwd_hat = F_warp(I_bwd; D_fwd; P_e) is
    `warp_image_rigid(I_t0, depth_t1, exp_se3(xi), K)` and I_bwd_hat = F_warp(I_fwd; D_bwd; -P_e)
    is `warp_image_rigid(I_t1, depth_t0, inverse_se3(exp_se3(xi)), K)`.
    """
    coords, in_front = rigid_coords(depth_tgt, T_src_tgt, K)
    warped, inside = sample(image, coords)
    return warped * in_front, inside & in_front


def ego_motion_compensate(
    stack: Tensor, depth: Tensor, xi: Tensor, K: Tensor
) -> tuple[Tensor, Tensor]:
    """Paper Eq. 2: every bin of the event frame stack warped to the reference time t1.

    Args:
        stack: (B, Nb, H, W) event frame stack over [t0, t1), bin 0 oldest.
        depth: (B, 1, H, W) z-depth at the reference time t1, metres.
        xi: (B, 6) (w, v) = log_se3(T_t0_t1), the pose change t1 -> t0 (maps points from the camera
            at t1 to the camera at t0); rad and metres.
        K: (B, 3, 3) intrinsics of the stack's resolution.

    Returns:
        bins: (B, Nb, H, W) bin b sampled at p(b) ~ K exp_se3(alpha_b xi) D(p) K^-1 p; zero where
            that point is behind the camera. S_mc = bins.sum(1).
        valid: (B, Nb, H, W) bool, p(b) inside the image and in front of the camera.

    For the reversed window (compensation at t0) pass the reversed stack, the depth at t0 and
    `inverse_xi(xi)` (see the module docstring). Differentiable in stack, depth and xi.
    """
    B, Nb, H, W = stack.shape
    alpha = bin_fractions(Nb, device=xi.device, dtype=xi.dtype)
    T_bin_t1 = interpolate_pose(xi, alpha.expand(B, Nb)).to(depth.dtype)  # (B, Nb, 4, 4)
    points = backproject(depth, K).flatten(2)[:, None]  # (B, 1, 3, H*W), frame at t1
    K = K.to(depth.dtype)[:, None]
    # K (R X + t) = (K R) X + K t: one 3x3 product per pixel and bin instead of two.
    q = (K @ T_bin_t1[..., :3, :3]) @ points + K @ T_bin_t1[..., :3, 3:]  # (B, Nb, 3, H*W)
    return _sample_bins(stack, q.view(B * Nb, 3, H, W))


def ego_motion_compensate_rotation(
    stack: Tensor, rotation: Tensor, K: Tensor
) -> tuple[Tensor, Tensor]:
    """Paper Eq. 1 (rotation only, no depth): p(b) ~ K R(b) K^-1 p_mc.

    Args:
        stack: (B, Nb, H, W) event frame stack over [t0, t1), bin 0 oldest.
        rotation: R_t0_t1, the rotation from the camera at t1 to the camera at t0, either (B, 3)
            axis-angle (rad) or (B, 3, 3) matrix. R(b) = so3_exp(alpha_b w).
        K: (B, 3, 3) intrinsics.

    Returns:
        (bins (B, Nb, H, W), valid (B, Nb, H, W) bool), as `ego_motion_compensate`.
    """
    B, Nb, H, W = stack.shape
    w = so3_log(rotation) if rotation.dim() == 3 else rotation
    alpha = bin_fractions(Nb, device=w.device, dtype=w.dtype)
    R_bin_t1 = so3_exp(alpha[None, :, None] * w[:, None])  # (B, Nb, 3, 3)
    K = K.to(w.dtype)
    H_bin = K[:, None] @ R_bin_t1 @ torch.linalg.inv(K)[:, None]
    return _sample_bins(stack, _apply_homography(H_bin.flatten(0, 1), H, W))


def homography_from_corners(offsets: Tensor, height: int, width: int) -> Tensor:
    """(B, 3, 3) homography mapping TARGET pixels to SOURCE pixels, from four corner offsets.

    Args:
        offsets: (B, 4, 2) displacement (du, dv) in pixels of the image corners from the target to
            the source, ordered top-left, top-right, bottom-right, bottom-left; the corners are the
            pixel centres (0, 0), (W - 1, 0), (W - 1, H - 1), (0, H - 1).
        height, width: image size the offsets refer to.

    Zero offsets give the identity, equal offsets a pure translation by that offset.
    """
    corners = torch.tensor(
        [[0.0, 0.0], [width - 1.0, 0.0], [width - 1.0, height - 1.0], [0.0, height - 1.0]],
        dtype=offsets.dtype,
        device=offsets.device,
    ).expand_as(offsets)
    return get_perspective_transform(corners, corners + offsets)


def homography_compensate(
    stack: Tensor, offsets: Tensor, height: int, width: int
) -> tuple[Tensor, Tensor]:
    """Homography ego-motion compensation (EV-IMO variant) of a stack to t1.

    Args:
        stack: (B, Nb, H, W) event frame stack over [t0, t1), bin 0 oldest; H, W must equal
            height, width.
        offsets: (B, 4, 2) corner offsets (pixels) of the whole window, t1 -> t0, as in
            `homography_from_corners`. Bin b uses the offsets scaled by alpha_b.
        height, width: image size of the offsets.

    Returns:
        (bins (B, Nb, H, W), valid (B, Nb, H, W) bool), as `ego_motion_compensate`.
    """
    B, Nb, H, W = stack.shape
    if (height, width) != (H, W):
        raise ValueError(f"stack is {H}x{W} but the offsets refer to a {height}x{width} image")
    alpha = bin_fractions(Nb, device=offsets.device, dtype=offsets.dtype)
    bin_offsets = alpha[None, :, None, None] * offsets[:, None]  # (B, Nb, 4, 2)
    H_bin = homography_from_corners(bin_offsets.flatten(0, 1), height, width)
    return _sample_bins(stack, _apply_homography(H_bin, H, W))


def warp_image_homography(image: Tensor, H_mat: Tensor) -> tuple[Tensor, Tensor]:
    """Backward warp by a homography: output(p) = image(H p).

    Args:
        image: (B, C, H, W) source image.
        H_mat: (B, 3, 3) homography mapping TARGET pixels to SOURCE pixels
            (`homography_from_corners`).

    Returns:
        (sampled (B, C, H, W), valid (B, 1, H, W) bool: inside the source and z > 0), as `sample`.
    """
    _, _, H, W = image.shape
    coords, z = _dehomogenise(_apply_homography(H_mat.to(image.dtype), H, W))
    sampled, inside = sample(image, coords)
    in_front = z > Z_EPS
    return sampled * in_front, inside & in_front


def _dehomogenise(q: Tensor) -> tuple[Tensor, Tensor]:
    """(N, 2, H, W) pixel coordinates and (N, 1, H, W) z of homogeneous pixels q: (N, 3, H, W)."""
    z = q[:, 2:]
    return q[:, :2] / z.clamp(min=Z_EPS), z


def _apply_homography(H_mat: Tensor, height: int, width: int) -> Tensor:
    """(N, 3, H, W) homogeneous image H p of every pixel p, for H_mat: (N, 3, 3)."""
    uv = pixel_grid(height, width, H_mat.device, H_mat.dtype).flatten(2)  # (1, 2, H*W)
    homog = torch.cat((uv, torch.ones_like(uv[:, :1])), 1)
    return (H_mat @ homog).view(-1, 3, height, width)


def _sample_bins(stack: Tensor, q: Tensor) -> tuple[Tensor, Tensor]:
    """Each bin of stack: (B, Nb, H, W) sampled at its homogeneous pixels q: (B*Nb, 3, H, W)."""
    B, Nb, H, W = stack.shape
    coords, z = _dehomogenise(q)
    sampled, inside = sample(stack.reshape(B * Nb, 1, H, W), coords)
    in_front = z > Z_EPS
    bins = (sampled * in_front).view(B, Nb, H, W)
    return bins, (inside & in_front).view(B, Nb, H, W)
