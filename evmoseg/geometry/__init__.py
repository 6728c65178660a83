"""Pure, batched, differentiable torch geometry: SE(3) poses, pinhole camera, backward warps.

Conventions (details in each module): `T_a_b` maps points from frame b to frame a; xi = (w, v) is
rotation first with the DECOUPLED exponential R = so3_exp(w), t = v; pixels are (u = column,
v = row) with integers at pixel centres; the paper's pose change is xi = log of T_t0_t1 (t1 -> t0).
"""

from evmoseg.geometry.camera import (
    Z_EPS,
    backproject,
    flip_intrinsics,
    flip_pose,
    pixel_grid,
    project,
    scale_intrinsics,
    transform_points,
)
from evmoseg.geometry.se3 import (
    bin_fractions,
    compose,
    exp_se3,
    hat,
    interpolate_pose,
    inverse_se3,
    inverse_xi,
    log_se3,
    so3_exp,
    so3_log,
    vee,
)
from evmoseg.geometry.warp import (
    ego_motion_compensate,
    ego_motion_compensate_rotation,
    homography_compensate,
    homography_from_corners,
    rigid_coords,
    rigid_flow,
    sample,
    warp_by_flow,
    warp_image_homography,
    warp_image_rigid,
)

__all__ = [
    "Z_EPS",
    "backproject",
    "bin_fractions",
    "compose",
    "ego_motion_compensate",
    "ego_motion_compensate_rotation",
    "exp_se3",
    "flip_intrinsics",
    "flip_pose",
    "hat",
    "homography_compensate",
    "homography_from_corners",
    "warp_image_homography",
    "interpolate_pose",
    "inverse_se3",
    "inverse_xi",
    "log_se3",
    "pixel_grid",
    "project",
    "rigid_coords",
    "rigid_flow",
    "sample",
    "scale_intrinsics",
    "so3_exp",
    "so3_log",
    "transform_points",
    "vee",
    "warp_by_flow",
    "warp_image_rigid",
]
