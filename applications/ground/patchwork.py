"""Patchwork++ (pypatchworkpp) ground segmentation with every parameter set explicitly.

The binding leaves some parameters uninitialised (`intensity_thr`), so each one comes from
PatchworkConfig; reflected-noise removal (RNR) needs intensity and is off without it.
Patchwork++ puts points outside its range into the non-ground set; they are labelled out of
range here. Its constructor prints to stdout, which is silenced.
"""

from __future__ import annotations

import contextlib
import os

import numpy as np

from applications.ground.config import PatchworkConfig
from applications.ground.labels import GroundLabel


@contextlib.contextmanager
def quiet_stdout():
    """Silence C-level stdout (the constructor's banner) for the duration of the block."""
    import sys

    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 1)
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def patchwork_parameters(cfg: PatchworkConfig, sensor_height_m: float, has_intensity: bool):
    """pypatchworkpp.Parameters with every field from `cfg` (RNR only with intensity)."""
    import pypatchworkpp

    p = pypatchworkpp.Parameters()
    p.verbose = False
    p.sensor_height = float(sensor_height_m)
    p.num_iter = cfg.num_iter
    p.num_lpr = cfg.num_lpr
    p.num_min_pts = cfg.num_min_pts
    p.num_zones = cfg.num_zones
    p.num_rings_of_interest = cfg.num_rings_of_interest
    p.th_seeds = cfg.th_seeds
    p.th_dist = cfg.th_dist
    p.th_seeds_v = cfg.th_seeds_v
    p.th_dist_v = cfg.th_dist_v
    p.max_range = cfg.max_range_m
    p.min_range = cfg.min_range_m
    p.uprightness_thr = cfg.uprightness_thr
    p.adaptive_seed_selection_margin = cfg.adaptive_seed_selection_margin
    p.enable_RNR = cfg.enable_rnr and has_intensity
    p.enable_RVPF = cfg.enable_rvpf
    p.enable_TGR = cfg.enable_tgr
    p.RNR_ver_angle_thr = cfg.rnr_ver_angle_thr
    p.RNR_intensity_thr = cfg.rnr_intensity_thr
    p.intensity_thr = cfg.intensity_thr
    p.max_flatness_storage = cfg.max_flatness_storage
    p.max_elevation_storage = cfg.max_elevation_storage
    p.num_rings_each_zone = list(cfg.num_rings_each_zone)
    p.num_sectors_each_zone = list(cfg.num_sectors_each_zone)
    p.elevation_thr = list(cfg.elevation_thr)
    p.flatness_thr = list(cfg.flatness_thr)
    return p


class PatchworkSegmenter:
    """Patchwork++ for a LiDAR sensor_height_m above the ground (a GroundSegmenter)."""

    def __init__(self, cfg: PatchworkConfig, sensor_height_m: float, has_intensity: bool):
        import pypatchworkpp

        self.cfg = cfg
        self.use_intensity = cfg.enable_rnr and has_intensity
        params = patchwork_parameters(cfg, sensor_height_m, has_intensity)
        with quiet_stdout():
            self._pw = pypatchworkpp.patchworkpp(params)

    def segment(self, points_lidar: np.ndarray, intensity: np.ndarray | None) -> np.ndarray:
        """(N,) uint8 codes: ground, obstacle, or out of range (outside [min, max] range)."""
        n = len(points_lidar)
        labels = np.full(n, GroundLabel.OBSTACLE, np.uint8)
        if n == 0:
            return labels
        if self.use_intensity and intensity is not None:
            cloud = np.column_stack([points_lidar, intensity]).astype(np.float32)
        else:
            cloud = np.ascontiguousarray(points_lidar, np.float32)
        self._pw.estimateGround(cloud)
        labels[self._pw.getGroundIndices()] = GroundLabel.GROUND
        r = np.hypot(points_lidar[:, 0], points_lidar[:, 1])
        labels[(r < self.cfg.min_range_m) | (r > self.cfg.max_range_m)] = GroundLabel.OUT_OF_RANGE
        return labels
