"""Configuration of the synthetic world and its sensors; profiles live in configs/sim/profiles/."""

from __future__ import annotations

from pathlib import Path

from pydantic import field_validator

from evmoseg.config import CONFIG_DIR, Config, load_config
from evmoseg.errors import ConfigError
from evmoseg.sim.event_camera import EventCameraConfig
from evmoseg.sim.lidar import LidarSimConfig

PROFILE_DIR = CONFIG_DIR / "sim" / "profiles"


class StreetConfig(Config):
    """The procedural street and its traffic. Densities are per 100 m of route and side."""

    cruise_mps: tuple[float, float] = (4.0, 8.0)
    stop_prob_per_s: float = 0.04
    turn_prob: float = 0.3
    turn_radius_m: tuple[float, float] = (12.0, 25.0)
    straight_m: tuple[float, float] = (40.0, 90.0)
    road_half_width_m: float = 5.5
    sidewalk_m: float = 3.0
    building_width_m: tuple[float, float] = (8.0, 20.0)
    building_gap_m: tuple[float, float] = (0.5, 6.0)
    building_height_m: tuple[float, float] = (6.0, 24.0)
    setback_m: tuple[float, float] = (0.5, 4.0)
    poles_per_100m: float = 6.0
    vegetation_per_100m: float = 5.0
    parked_per_100m: float = 6.0
    same_dir_per_100m: float = 1.0
    oncoming_per_100m: float = 2.0
    crossing_per_100m: float = 0.8
    pedestrians_per_100m: float = 3.0
    crossing_pedestrians_per_100m: float = 0.6
    cyclists_per_100m: float = 0.6
    ego_speed_follower_prob: float = 0.3
    # same-direction vehicles ahead: ego origin to a car's centre (a bus's rear sits where the
    # rear of a car of mean length would)
    follower_gap_m: tuple[float, float] = (12.0, 45.0)
    heavy_share: float = 0.0  # buses / trucks among the same-direction vehicles
    undulation_m: float = 0.25
    roughness_m: float = 0.05


class CameraSimConfig(Config):
    """Event/frame camera: DSEC-like pinhole (f scales with width), mounting, render rate."""

    focal_px_at_640: float = 569.0
    mount_height_m: float = 1.4
    mount_forward_m: float = 1.0
    pitch_down_deg: float = 2.0
    max_px_per_render: float = 1.0
    min_render_dt_ms: float = 0.5
    max_render_dt_ms: float = 5.0
    frame_rate_hz: float = 20.0


class ImuSimConfig(Config):
    """IMU (co-located with the LiDAR): rate, white noise and constant biases."""

    rate_hz: float = 1000.0
    gyro_noise: float = 0.002  # rad/s per sample
    accel_noise: float = 0.02  # m/s^2 per sample
    gyro_bias: tuple[float, float, float] = (0.0005, -0.0003, 0.0002)
    accel_bias: tuple[float, float, float] = (0.02, -0.01, 0.03)


class SimConfig(Config):
    """Root config of one synthetic sequence (`python -m evmoseg.sim`)."""

    street: StreetConfig = StreetConfig()
    camera: CameraSimConfig = CameraSimConfig()
    events: EventCameraConfig = EventCameraConfig()
    lidar: LidarSimConfig = LidarSimConfig()
    imu: ImuSimConfig = ImuSimConfig()
    warmup_s: float = 0.1
    baseline_m: float = 0.6
    # an actor is labelled moving while faster than this over the preceding window (World)
    moving_min_speed_mps: float = 0.3
    moving_window_s: float = 0.1

    @field_validator("warmup_s")
    @classmethod
    def _positive(cls, v: float) -> float:
        if v <= 0:
            raise ValueError("must be positive")
        return v


def profile_names() -> list[str]:
    return sorted(p.stem for p in PROFILE_DIR.glob("*.yaml"))


def load_profile(name: str, overrides: tuple[str, ...] | list[str] = ()) -> SimConfig:
    """The SimConfig of profile `name` (configs/sim/profiles/<name>.yaml) with overrides."""
    path = PROFILE_DIR / f"{name}.yaml"
    if not path.is_file():
        raise ConfigError(f"unknown profile {name!r}: choose from {', '.join(profile_names())}")
    return load_config(SimConfig, Path(path), overrides)
