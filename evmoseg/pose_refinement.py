"""Test-time refinement of the pose net's window motion by contrast maximisation.

The pose net's heading and speed are the weak parts of its estimate on the synthetic drives: it
under-turns (about a third of the GT angle in turns) and regresses its speed towards the training
mean, and both drift the chained events-only odometry. Per window, this maximises the contrast of
the ego-motion compensated stack (the paper's L_cm, `losses.contrast`) over a few parameters
around the net's estimate, on the predicted depth, counting only the pixels the segmentation calls
static (moving objects compensate differently and pull the optimum away).

Refined parameters: the rotation about the chosen camera axes (default y, the camera's vertical:
the heading of a level camera on a ground vehicle) and, optionally, the log of the translation's
length (its direction is kept). Refining all three rotation axes and the translation direction
fits the depth net's errors instead (pitch and roll pick up a bias): measured worse on the
synthetic drives, so the default is the planar-vehicle subset.

On straight stretches the contrast's optimum about the vertical axis is noise around zero, worse
than the net's own small rotation: a refined rotation replaces the net's only where it exceeds
`rotation_gate_rad` (the turns, where the net under-turns): 0.008 rad, the middle of the
plateau of 0.006-0.012 rad on the three validation drives (docs/TRAINING.md).

Speed: the gradient of L_cm comes in closed form (`ContrastProblem`: the compensated image and
its derivatives in the parameters from one sampling of the bins and of their exact bilinear
slopes) instead of by autograd; each parameter takes sign steps whose size grows while the
gradient keeps its sign and halves when it flips, a step that made L_cm worse being taken back
(iRprop+, Igel and Huesken 2000): 10 evaluations instead of 40 Adam steps, at about the same
optimum (docs/TRAINING.md); the windows of a batch are refined together, each on its own.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor

from evmoseg.geometry.camera import Z_EPS, backproject
from evmoseg.geometry.se3 import bin_fractions, so3_exp
from evmoseg.losses.photometric import erode_mask
from evmoseg.segmentation.config import PoseRefinementConfig

_CONTRAST_EPS = 1e-6  # as losses.contrast.contrast_loss
_INSIDE_TOL_PX = 1e-3  # as geometry.warp.sample


def _apply(xi: Tensor, delta: Tensor, cfg: PoseRefinementConfig) -> Tensor:
    """xi (B,6) with the rotation of the refined axes shifted and the translation rescaled by
    the parameters delta (B,P): one per refined axis (in rotation steps, in the order of
    cfg.rotation_axes), then the log-length (in log-speed steps) when cfg.speed."""
    columns = list(xi[:, :3].unbind(1))
    for k, axis in enumerate(cfg.rotation_axes):
        columns[axis] = columns[axis] + delta[:, k] * cfg.rotation_step_rad
    w = torch.stack(columns, 1)
    v = xi[:, 3:]
    if cfg.speed:
        v = v * torch.exp(delta[:, -1:] * cfg.log_speed_step)
    return torch.cat([w, v], dim=1)


def _bin_projections(xi: Tensor, K: Tensor, num_bins: int) -> Tensor:
    """(B,Nb,3,4) K [R_b | t_b] of every bin's partial pose exp_se3(alpha_b xi), xi (B,6)."""
    alpha = bin_fractions(num_bins, device=xi.device, dtype=xi.dtype)  # (Nb,)
    R = so3_exp(alpha[None, :, None] * xi[:, None, :3])  # (B,Nb,3,3)
    t = alpha[None, :, None, None] * xi[:, None, 3:, None]  # (B,Nb,3,1)
    return K[:, None].to(xi.dtype) @ torch.cat([R, t], dim=-1)


def sobel(images: Tensor) -> Tensor:
    """(N,C,2,H,W) normalised Sobel derivatives (d/du, d/dv) of images (N,C,H,W) with the
    border replicated: kornia's `spatial_gradient(mode="sobel")`, by separable slicing (a
    convolution with one input channel is several times slower on the CPU)."""
    p = F.pad(images, (1, 1, 1, 1), mode="replicate")
    du = p[..., 2:] - p[..., :-2]  # (N,C,H+2,W)
    dv = p[..., 2:, :] - p[..., :-2, :]  # (N,C,H,W+2)
    gu = (du[..., :-2, :] + 2 * du[..., 1:-1, :] + du[..., 2:, :]) * 0.125
    gv = (dv[..., :-2] + 2 * dv[..., 1:-1] + dv[..., 2:]) * 0.125
    return torch.stack([gu, gv], dim=2)


class ContrastProblem:
    """L_cm of a batch of windows as a function of the refinement parameters, with its gradient.

    stack (B,Nb,H,W), depth (B,1,H,W) m at t1, xi (B,6) the net's motion, K (B,3,3), static
    (B,1,H,W) bool pixels that may count. What does not depend on the parameters (the points,
    the zero-bordered bins, the contrast of the uncompensated image) is computed once.
    """

    def __init__(
        self,
        stack: Tensor,
        depth: Tensor,
        xi: Tensor,
        K: Tensor,
        static: Tensor,
        cfg: PoseRefinementConfig,
    ):
        B, Nb, H, W = stack.shape
        self.cfg, self.shape = cfg, (B, Nb, H, W)
        self.xi = xi.double()
        self.K = K.double().expand(B, 3, 3)
        self.static = static
        points = backproject(depth, K.to(depth.dtype).expand(B, 3, 3)).flatten(2)  # (B,3,HW)
        self.points = torch.cat([points, torch.ones_like(points[:, :1])], 1)  # (B,4,HW)
        # per pixel of the zero-bordered bins, the coefficients of the bilinear patch to its
        # right and below: bin(x0 + fu, y0 + fv) = c0 + c1 fu + c2 fv + c3 fu fv
        b = F.pad(stack, (1, 2, 1, 2))  # (B,Nb,H+3,W+3): the patches of the last row / column
        b00, b10, b01, b11 = b[..., :-1, :-1], b[..., :-1, 1:], b[..., 1:, :-1], b[..., 1:, 1:]
        c = torch.stack([b00, b10 - b00, b01 - b00, b11 - b10 - b01 + b00])
        self.patches = c.reshape(4, B, Nb, -1)  # (4,B,Nb,(H+2)(W+2))
        energy = sobel(stack.sum(dim=1, keepdim=True)).square().sum(dim=2)
        self.energy_in = energy[:, 0]  # (B,H,W) ||grad S||^2

    def _projections(self, delta: Tensor) -> tuple[Tensor, Tensor]:
        """(B,Nb,3,4) bin projections at delta (B,P) and their derivatives (B,P,Nb,3,4), the
        latter by central differences on these small float64 matrices (error ~1e-9)."""
        B, P = delta.shape
        h = 1e-4
        steps = torch.eye(P, dtype=delta.dtype) * h  # (P,P)
        probes = torch.cat([delta[:, None], delta[:, None] + steps, delta[:, None] - steps], 1)
        xi = self.xi[:, None].expand(B, 1 + 2 * P, 6).reshape(-1, 6)
        K = self.K[:, None].expand(B, 1 + 2 * P, 3, 3).reshape(-1, 3, 3)
        M = _bin_projections(_apply(xi, probes.reshape(-1, P), self.cfg), K, self.shape[1])
        M = M.view(B, 1 + 2 * P, *M.shape[1:])
        return M[:, 0], (M[:, 1 : 1 + P] - M[:, 1 + P :]) / (2 * h)

    def loss_and_gradient(self, delta: Tensor) -> tuple[Tensor, Tensor]:
        """((B,) L_cm = F_cm(S) / (F_cm(S_mc) + eps) per window, (B,P) its gradient) at delta
        (B,P) float64; a window without a counted pixel scores 1 with zero gradient.

        With q_b = M_b (X, 1) the homogeneous pixel of bin b (M_b = K [R_b | t_b]) and
        (u, v) = q_b / z_b, the derivative of S_mc = sum_b bin_b(u, v) in parameter i is
        sum_b (s_u (dq_0 - u dq_2) + s_v (dq_1 - v dq_2)) / z_b with the bilinear slopes s_u,
        s_v and dq = dM_b/di (X, 1): one matrix product over bins and rows. The value and both
        slopes come from the bilinear patch each point falls in (zero outside the image, as the
        warp's sampling). Points out of view or behind the camera get a clamped patch and no
        care: no counted pixel's Sobel stencil reaches them.
        """
        B, Nb, H, W = self.shape
        P = delta.shape[1]
        M, dM = self._projections(delta)
        dtype = self.points.dtype
        q = (M.to(dtype).reshape(B, Nb * 3, 4) @ self.points).view(B, Nb, 3, H * W)
        z = q[:, :, 2]
        inv_z = z.clamp(min=Z_EPS).reciprocal()
        u, v = q[:, :, 0] * inv_z, q[:, :, 1] * inv_z  # (B,Nb,HW)
        tol = _INSIDE_TOL_PX
        u_min, u_max = u.aminmax(dim=1)
        v_min, v_max = v.aminmax(dim=1)
        valid = (z.amin(dim=1) > Z_EPS) & (u_min >= -tol) & (u_max <= W - 1 + tol)
        valid &= (v_min >= -tol) & (v_max <= H - 1 + tol)  # (B,HW) in view in every bin
        x0 = u.floor().clamp_(-1, W - 1)
        y0 = v.floor().clamp_(-1, H - 1)
        fu, fv = u - x0, v - y0
        index = (x0 + 1).addcmul_(y0 + 1, torch.tensor(W + 2.0, dtype=dtype)).long()
        c0, c1, c2, c3 = (c.gather(2, index) for c in self.patches)  # (B,Nb,HW) each
        s_u = torch.addcmul(c1, c3, fv)  # the bilinear slopes
        s_v = torch.addcmul(c2, c3, fu)
        S_mc = torch.addcmul(c0, c1, fu).addcmul_(fv, s_v).sum(1)  # (B,HW)
        weights = torch.empty(B, Nb, 3, H * W, dtype=dtype)
        a, c = weights[:, :, 0], weights[:, :, 1]
        torch.mul(s_u, inv_z, out=a)
        torch.mul(s_v, inv_z, out=c)
        torch.mul(a, u, out=weights[:, :, 2])
        weights[:, :, 2].addcmul_(c, v).neg_()
        weights = weights.view(B, Nb * 3, H * W)
        dM_t = dM.to(dtype).permute(0, 1, 4, 2, 3).reshape(B, P * 4, Nb * 3)
        J = ((dM_t @ weights).view(B, P, 4, H * W) * self.points[:, None]).sum(2)  # (B,P,HW)
        images = torch.cat([S_mc[:, None], J], 1).view(B, 1 + P, H, W)
        grads = sobel(images)  # (B,1+P,2,H,W)
        keep = erode_mask(valid.view(B, 1, H, W) & self.static)[:, 0]  # (B,H,W)
        count = keep.sum(dim=(1, 2))
        n = count.clamp(min=1).to(dtype)
        g0 = grads[:, 0]  # (B,2,H,W)
        f_mc = (g0.square().sum(1) * keep).sum(dim=(1, 2)) / n
        df_mc = 2 * ((g0[:, None] * grads[:, 1:]).sum(2) * keep[:, None]).sum(dim=(2, 3))
        df_mc = df_mc / n[:, None]
        f_in = (self.energy_in * keep).sum(dim=(1, 2)) / n
        ratio = f_in / (f_mc + _CONTRAST_EPS)
        grad = -(ratio / (f_mc + _CONTRAST_EPS))[:, None] * df_mc
        empty = count == 0
        ratio = torch.where(empty, torch.ones_like(ratio), ratio)
        grad = torch.where(empty[:, None], torch.zeros_like(grad), grad)
        return ratio.double(), grad.double()


def refine_pose(
    stack: Tensor,
    depth: Tensor,
    xi: Tensor,
    K: Tensor,
    moving: Tensor | None,
    cfg: PoseRefinementConfig,
) -> Tensor:
    """The window motions xi (B,6) = log T_t0_t1 refined by contrast maximisation; no gradient.

    stack (B,Nb,H,W) event frame stacks; depth (B,1,H,W) metres at t1; K (B,3,3) or (1,3,3)
    intrinsics of the stacks' resolution; moving (B,1,H,W) bool pixels excluded (dilated by
    cfg.mask_dilation_px), None for none. Every window is refined on its own (the batch only
    shares the work). A refined rotation within cfg.rotation_gate_rad of
    zero gives way to the net's. Returns xi unchanged when cfg.iterations is 0 or nothing is
    refined.
    """
    if cfg.iterations == 0 or (not cfg.rotation_axes and not cfg.speed):
        return xi
    with torch.no_grad():
        stack, depth = (t.detach().float().contiguous() for t in (stack, depth))
        static = torch.ones_like(depth, dtype=torch.bool)
        if moving is not None:
            k = 2 * cfg.mask_dilation_px + 1
            grown = F.max_pool2d(moving.float(), k, stride=1, padding=cfg.mask_dilation_px)
            static = grown == 0
        problem = ContrastProblem(stack, depth, xi.detach(), K.detach(), static, cfg)
        delta = _irprop(problem, len(cfg.rotation_axes) + int(cfg.speed), cfg)
        refined = _apply(xi.detach().double(), delta, cfg).to(xi.dtype)
    w = torch.where(refined[:, :3].abs() > cfg.rotation_gate_rad, refined[:, :3], xi[:, :3])
    return torch.cat([w, refined[:, 3:]], dim=1)


def _irprop(problem: ContrastProblem, num_params: int, cfg: PoseRefinementConfig) -> Tensor:
    """(B,P) parameters after cfg.iterations iRprop+ steps from zero, per window and parameter:
    the step grows by 1.2 (up to cfg.max_step) while the gradient keeps its sign; when it flips
    the step halves and, if L_cm got worse, the last step is taken back."""
    B = problem.shape[0]
    delta = torch.zeros(B, num_params, dtype=torch.float64)
    step = torch.full_like(delta, cfg.first_step)
    previous_delta, previous_grad, previous_loss = delta, torch.zeros_like(delta), None
    for _ in range(cfg.iterations):
        loss, grad = problem.loss_and_gradient(delta)
        agree = grad * previous_grad
        flipped = agree < 0
        step = torch.where(agree > 0, (step * 1.2).clamp(max=cfg.max_step), step)
        step = torch.where(flipped, (step * 0.5).clamp(min=1e-3), step)
        worse = flipped
        if previous_loss is not None:
            worse = flipped & (loss > previous_loss)[:, None]
        moved = torch.where(flipped, delta, delta - torch.sign(grad) * step)
        moved = torch.where(worse, previous_delta, moved)
        previous_delta, previous_loss = delta, loss
        previous_grad = torch.where(flipped, torch.zeros_like(grad), grad)
        delta = moved.clamp(-cfg.max_offset, cfg.max_offset)
    return delta
