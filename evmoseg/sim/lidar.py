"""A Velodyne VLP-16 model for the synthetic world: rolling sweep, noise, drop-outs, labels.

Sensor frame (`lidar`): x forward, y left, z up, metres (the velodyne_pointcloud convention). A
beam's azimuth is measured counter-clockwise from +x about +z (atan2(y, x)); its elevation is
atan2(z, hypot(x, y)). Ring r is the r-th entry of the elevation list, ascending from -15 deg
(ring 0) to +15 deg (ring 15) in 2 deg steps, as the ROS driver numbers them.

Sweep: the head spins clockwise seen from above (like the real VLP-16, so azimuth decreases with
time) starting at `start_azimuth_deg`; column j of the scan stamped `t_us` fires at
t_us + j / (columns * rate_hz) s, all 16 lasers of a column at that instant (the real 2.3 us laser
stagger is ignored). Every column has its own sensor pose T_world_lidar(t) and its points are
expressed in the sensor frame AT THAT COLUMN'S FIRING TIME, i.e. the cloud is not deskewed, like a
DSEC/Velodyne cloud. Moving bodies are placed per azimuth slice (`slices` contiguous groups of
columns, each cast against `world.scene_at(slice mid time)`), so they move during the sweep too
(at 36 slices a body is off by at most half a slice, 1.4 ms of its motion).

Returns: range = true distance + N(0, range_sigma_m), kept within [min_range_m, max_range_m);
no return on misses (sky); random drop-outs plus grazing drop-outs whose probability ramps from 0
at |cos(incidence)| = grazing_cos to `grazing_dropout` at |cos| = 0. Intensity is a Velodyne-like
calibrated reflectivity, float32 in [0, 255]: 255 * albedo * |cos(incidence)| (Lambertian, no range
fall-off because the sensor calibrates it out).

Labels per point: 0 ground (the hit body's label is in GROUND_CLASSES), 1 static, 2 dynamic (the
hit body is an actor moving at mid-sweep, `World.moving_at`), plus the hit body's instance id.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from pydantic import Field, model_validator

from evmoseg.config import Config
from evmoseg.data.lidar_types import US_PER_S, LidarScan
from evmoseg.sim.world import World

logger = logging.getLogger(__name__)

LABEL_GROUND = 0
LABEL_STATIC = 1
LABEL_DYNAMIC = 2


class LidarSimConfig(Config):
    """VLP-16 model parameters (defaults: a VLP-16 at 10 Hz with DSEC-like noise).

    Elevations come from `ring_elevations_deg` when given (ring r = r-th entry), else `rings`
    values evenly spaced in [min_elevation_deg, max_elevation_deg].
    """

    rate_hz: float = Field(10.0, gt=0.0)
    columns: int = Field(1800, ge=1)
    rings: int = Field(16, ge=1)
    min_elevation_deg: float = Field(-15.0, ge=-90.0, le=90.0)
    max_elevation_deg: float = Field(15.0, ge=-90.0, le=90.0)
    ring_elevations_deg: tuple[float, ...] | None = None
    start_azimuth_deg: float = 180.0  # the sweep starts (and is cut) behind the vehicle
    clockwise: bool = True
    range_sigma_m: float = Field(0.02, ge=0.0)
    min_range_m: float = Field(0.9, ge=0.0)
    max_range_m: float = Field(100.0, gt=0.0)
    dropout: float = Field(0.01, ge=0.0, le=1.0)
    grazing_dropout: float = Field(0.5, ge=0.0, le=1.0)
    grazing_cos: float = Field(0.1, gt=0.0, le=1.0)
    slices: int = Field(36, ge=1)

    @model_validator(mode="after")
    def _check(self) -> LidarSimConfig:
        if self.ring_elevations_deg is None and self.min_elevation_deg > self.max_elevation_deg:
            raise ValueError("min_elevation_deg must not exceed max_elevation_deg")
        if self.ring_elevations_deg is not None and not self.ring_elevations_deg:
            raise ValueError("ring_elevations_deg must not be empty")
        if self.min_range_m >= self.max_range_m:
            raise ValueError("min_range_m must be below max_range_m")
        if self.slices > self.columns:
            raise ValueError("slices must not exceed columns")
        return self

    @property
    def period_us(self) -> float:
        """Sweep duration in microseconds (1e6 / rate_hz)."""
        return US_PER_S / self.rate_hz

    def elevations_rad(self) -> np.ndarray:
        """(R,) beam elevations in radians, index = ring."""
        if self.ring_elevations_deg is not None:
            return np.deg2rad(np.asarray(self.ring_elevations_deg, np.float64))
        return np.deg2rad(np.linspace(self.min_elevation_deg, self.max_elevation_deg, self.rings))

    def azimuths_rad(self) -> np.ndarray:
        """(C,) column azimuths in radians, CCW from +x, in firing order, wrapped to (-pi, pi]."""
        step = 2.0 * np.pi / self.columns * (-1.0 if self.clockwise else 1.0)
        az = np.deg2rad(self.start_azimuth_deg) + step * np.arange(self.columns)
        return np.pi - np.mod(np.pi - az, 2.0 * np.pi)

    def column_offsets_us(self) -> np.ndarray:
        """(C,) int64 firing time of each column relative to the scan stamp, microseconds."""
        return np.rint(np.arange(self.columns) * self.period_us / self.columns).astype(np.int64)

    def beam_directions(self) -> np.ndarray:
        """(C, R, 3) unit beam directions in the LiDAR frame, column-major (firing order)."""
        az = self.azimuths_rad()[:, None]
        el = self.elevations_rad()[None, :]
        return np.stack(
            np.broadcast_arrays(np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)),
            axis=-1,
        )


@dataclass(frozen=True, eq=False)
class SimulatedScan:
    """A simulated sweep and its ground truth.

    scan:     the LidarScan (points (N, 3) in the LiDAR frame at each point's firing time, stamp
              `t_us` = sweep start, `t_point_us` absolute, ring, intensity in [0, 255]).
    labels:   (N,) uint8, 0 ground / 1 static / 2 dynamic (LABEL_GROUND, ...).
    instance: (N,) int32 instance id of the hit body.
    """

    scan: LidarScan
    labels: np.ndarray
    instance: np.ndarray


def _label_codes(world: World, t_s: float) -> np.ndarray:
    """(B,) uint8 label code of every body at world time t_s."""
    return np.where(
        world.is_ground, LABEL_GROUND, np.where(world.moving_at(t_s), LABEL_DYNAMIC, LABEL_STATIC)
    ).astype(np.uint8)


def _as_rng(rng: np.random.Generator | int | None) -> np.random.Generator:
    return rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)


def simulate_scan(
    world: World,
    t_start_s: float,
    config: LidarSimConfig | None = None,
    rng: np.random.Generator | int | None = None,
    *,
    t0_us: int = 0,
) -> SimulatedScan:
    """Simulate the sweep starting at world time `t_start_s` (seconds).

    The stamp is t_us = t0_us + round(t_start_s * 1e6) (`t0_us`: dataset-clock microseconds of
    world time 0); column times are the stamp plus `column_offsets_us`, and each column is cast
    from T_world_lidar at exactly that microsecond. `rng` (a Generator or seed) draws range noise
    and drop-outs for every beam, hit or not, so a seed gives the same scan whatever it hits.
    Points are ordered by firing time (column), then ring.
    """
    config = config or LidarSimConfig()
    rng = _as_rng(rng)
    started = time.perf_counter()
    t_us = int(t0_us) + round(t_start_s * US_PER_S)
    offsets_us = config.column_offsets_us()  # (C,)
    t_col_s = (t_us - int(t0_us) + offsets_us) / US_PER_S  # (C,) world seconds
    dirs_lidar = config.beam_directions()  # (C, R, 3)
    n_cols, n_rings = dirs_lidar.shape[:2]

    T = world.T_world_lidar(t_col_s)  # (C, 4, 4)
    dirs_world = np.einsum("cij,crj->cri", T[:, :3, :3], dirs_lidar)
    origins = np.broadcast_to(T[:, None, :3, 3], dirs_world.shape)

    t_hit = np.empty((n_cols, n_rings))
    body = np.empty((n_cols, n_rings), np.int64)
    normal = np.empty((n_cols, n_rings, 3))
    has_moving = any(b.track is not None for b in world.bodies)
    scene = None
    for cols in np.array_split(np.arange(n_cols), config.slices):
        if scene is None or has_moving:
            # Moving bodies are frozen at the slice's mid time; a static world needs one scene.
            scene = world.scene_at(0.5 * (t_col_s[cols[0]] + t_col_s[cols[-1]]))
        hits = scene.cast(origins[cols], dirs_world[cols])
        t_hit[cols], body[cols], normal[cols] = hits.t_hit, hits.body, hits.normal_world

    noise = rng.standard_normal((n_cols, n_rings))
    u_drop = rng.random((n_cols, n_rings))
    hit = (body >= 0) & np.isfinite(t_hit)
    n_len = np.linalg.norm(normal, axis=-1)
    cos_inc = np.abs(np.einsum("cri,cri->cr", normal, dirs_world)) / np.where(n_len > 0, n_len, 1)
    p_graze = config.grazing_dropout * np.clip(1.0 - cos_inc / config.grazing_cos, 0.0, 1.0)
    p_drop = 1.0 - (1.0 - config.dropout) * (1.0 - p_graze)
    rng_m = np.where(hit, t_hit, 0.0) + config.range_sigma_m * noise
    keep = hit & (u_drop >= p_drop) & (rng_m >= config.min_range_m) & (rng_m < config.max_range_m)

    col_idx, ring_idx = np.nonzero(keep)  # row-major: time order, then ring
    hit_body = body[keep]
    # moving or standing as at mid-sweep (World.moving_at)
    codes = _label_codes(world, t_start_s + 0.5 * config.period_us / US_PER_S)
    intensity = np.clip(255.0 * world.albedo[hit_body] * cos_inc[keep], 0.0, 255.0)
    scan = LidarScan(
        t_us=t_us,
        points=rng_m[keep][:, None] * dirs_lidar[keep],
        intensity=intensity.astype(np.float32),
        ring=ring_idx.astype(np.uint16),
        t_point_us=t_us + offsets_us[col_idx],
    )
    logger.debug(
        "simulated scan at %d us: %d points in %.1f ms",
        t_us,
        scan.num_points,
        1e3 * (time.perf_counter() - started),
    )
    return SimulatedScan(scan=scan, labels=codes[hit_body], instance=world.instance_ids[hit_body])


def simulate_scans(
    world: World,
    t_start_s: float,
    n_scans: int,
    config: LidarSimConfig | None = None,
    rng: np.random.Generator | int | None = None,
    *,
    t0_us: int = 0,
) -> Iterator[SimulatedScan]:
    """`n_scans` consecutive sweeps, the k-th starting at t_start_s + k / rate_hz (seconds)."""
    config = config or LidarSimConfig()
    rng = _as_rng(rng)
    for k in range(n_scans):
        yield simulate_scan(world, t_start_s + k / config.rate_hz, config, rng, t0_us=t0_us)
