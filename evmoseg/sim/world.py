"""The synthetic world: rigid triangle-mesh bodies on smooth tracks, and ray casting against them.

Frames: `world` is z-up (x east, y north), metres. Each body has its own frame `body` in which its
vertices and its texture live; a static body sits at a fixed `pose` (T_world_body), a moving one
follows a `Track` that gives T_world_body(t) for any time array, so every sensor (camera, LiDAR
columns, IMU samples) can ask for the world at its own instant.

open3d's RaycastingScene cannot move geometry, so the static bodies are merged into one scene built
once and the moving bodies into a small scene rebuilt per instant; a cast takes the nearer hit.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import open3d as o3d

# Semantic classes; LiDAR labels derive from them (ground classes -> ground).
GROUND_CLASSES = ("ground", "road", "sidewalk", "kerb", "marking")


@dataclass(frozen=True)
class Material:
    """Surface appearance: base albedo in [0, 1], texture pattern, feature size (m), seed."""

    albedo: float
    pattern: str = "noise"  # noise | road | facade | car | foliage | marking | person
    scale_m: float = 0.5
    contrast: float = 0.5
    seed: int = 0


@dataclass
class Track:
    """A rigid motion: `poses(t_s) -> (N, 4, 4) T_world_body` for times (N,) in seconds."""

    poses: Callable[[np.ndarray], np.ndarray]


@dataclass
class Body:
    """A rigid triangle mesh: vertices (V, 3) in the body frame, triangles (F, 3) indices.

    instance_id > 0 is unique in the world; `moving` marks the actors (cars, pedestrians,
    cyclists), the motion-mask classes, which count as moving while their track moves them
    (`World.moving_at`); static bodies (track None) sit at the fixed pose T_world_body `pose`.
    """

    instance_id: int
    label: str
    vertices: np.ndarray
    triangles: np.ndarray
    material: Material
    moving: bool = False
    track: Track | None = None
    pose: np.ndarray = field(default_factory=lambda: np.eye(4))

    def __post_init__(self) -> None:
        self.vertices = np.asarray(self.vertices, np.float32).reshape(-1, 3)
        self.triangles = np.asarray(self.triangles, np.int32).reshape(-1, 3)
        if self.moving and self.track is None:
            raise ValueError(f"moving body {self.instance_id} needs a track")


@dataclass
class World:
    """All bodies plus the ego vehicle's track and its sensor mounts (T_vehicle_sensor, 4x4).

    An actor is labelled moving at time t (GT masks, LiDAR labels) when its origin travelled
    faster than `moving_min_speed_mps` on average over the preceding `moving_window_s` (one event
    window): an actor standing at a stop is static, as nothing in the events can tell it apart.
    """

    bodies: list[Body]
    ego: Track
    T_vehicle_cam: np.ndarray
    T_vehicle_lidar: np.ndarray
    duration_s: float
    sun_dir_world: np.ndarray = field(default_factory=lambda: _unit([0.4, 0.3, 0.85]))
    moving_min_speed_mps: float = 0.0
    moving_window_s: float = 0.1

    def __post_init__(self) -> None:
        ids = [b.instance_id for b in self.bodies]
        if len(set(ids)) != len(ids) or min(ids, default=1) < 1:
            raise ValueError("instance ids must be unique and positive")
        self.instance_ids = np.array(ids, np.int32)
        self.albedo = np.array([b.material.albedo for b in self.bodies], np.float64)
        self.is_ground = np.array([b.label in GROUND_CLASSES for b in self.bodies], bool)
        self.static_index = np.array(
            [i for i, b in enumerate(self.bodies) if b.track is None], np.int64
        )
        self.dynamic_index = np.array(
            [i for i, b in enumerate(self.bodies) if b.track is not None], np.int64
        )

    def T_world_cam(self, t_s: np.ndarray) -> np.ndarray:
        """(N, 4, 4) camera (camRect0) poses at times t_s (N,)."""
        return self.ego.poses(np.asarray(t_s, np.float64)) @ self.T_vehicle_cam

    def T_world_lidar(self, t_s: np.ndarray) -> np.ndarray:
        """(N, 4, 4) LiDAR poses at times t_s (N,)."""
        return self.ego.poses(np.asarray(t_s, np.float64)) @ self.T_vehicle_lidar

    def moving_at(self, t_s: float) -> np.ndarray:
        """(B,) bool: the bodies moving independently at world time t_s (seconds)."""
        flags = np.zeros(len(self.bodies), bool)
        t = np.array([t_s - self.moving_window_s, t_s], np.float64)
        min_travel_m = self.moving_min_speed_mps * self.moving_window_s
        for i in self.dynamic_index:
            if self.bodies[i].moving:
                p = self.bodies[i].track.poses(t)[:, :3, 3]
                flags[i] = np.linalg.norm(p[1] - p[0]) > min_travel_m
        return flags

    def body_poses(self, t_s: float) -> np.ndarray:
        """(B, 4, 4) T_world_body of every body at one time."""
        T = np.stack([b.pose for b in self.bodies]).astype(np.float64)
        t = np.array([t_s], np.float64)
        for i in self.dynamic_index:
            T[i] = self.bodies[i].track.poses(t)[0]
        return T

    @cached_property
    def _static_scene(self) -> tuple[o3d.t.geometry.RaycastingScene, np.ndarray]:
        """Scene of all static bodies (one geometry) and each triangle's body index."""
        verts, tris, owner, offset = [], [], [], 0
        for i in self.static_index:
            b = self.bodies[i]
            verts.append(b.vertices @ b.pose[:3, :3].T.astype(np.float32) + b.pose[:3, 3])
            tris.append(b.triangles + offset)
            owner.append(np.full(len(b.triangles), i, np.int64))
            offset += len(b.vertices)
        scene = o3d.t.geometry.RaycastingScene()
        if verts:
            scene.add_triangles(
                o3d.core.Tensor(np.concatenate(verts).astype(np.float32)),
                o3d.core.Tensor(np.concatenate(tris).astype(np.uint32)),
            )
        return scene, (np.concatenate(owner) if owner else np.zeros(0, np.int64))

    def scene_at(self, t_s: float) -> RayScene:
        """A ray-casting view of the world at time t_s (moving bodies placed at t_s)."""
        poses = self.body_poses(t_s)
        dynamic = o3d.t.geometry.RaycastingScene()
        for i in self.dynamic_index:
            b, T = self.bodies[i], poses[i]
            v = (b.vertices @ T[:3, :3].T + T[:3, 3]).astype(np.float32)
            dynamic.add_triangles(
                o3d.core.Tensor(v), o3d.core.Tensor(b.triangles.astype(np.uint32))
            )
        static, owner = self._static_scene
        return RayScene(static, owner, dynamic, self.dynamic_index, poses)


@dataclass
class Hits:
    """Ray-cast results for N rays: distance `t_hit` in units of the direction vectors (inf =
    miss), `body` index into World.bodies (-1 = miss), hit points in the world and in the hit
    body's frame, and world-frame surface normals (all float32, (N,) or (N, 3))."""

    t_hit: np.ndarray
    body: np.ndarray
    point_world: np.ndarray
    point_body: np.ndarray | None
    normal_world: np.ndarray

    @property
    def hit(self) -> np.ndarray:
        return self.body >= 0


class RayScene:
    """A world frozen at one instant, answering ray casts with body-level results."""

    def __init__(self, static, static_owner, dynamic, dynamic_index, poses):
        self.static, self.static_owner = static, static_owner
        self.dynamic, self.dynamic_index = dynamic, dynamic_index
        self.poses = poses.astype(np.float32)
        # bodies whose frame differs from the world frame (their points need transforming)
        self.moved = ~np.all(np.isclose(poses, np.eye(4)), axis=(1, 2))

    def to_body(self, p_world: np.ndarray, body: np.ndarray) -> np.ndarray:
        """Points (N, 3) expressed in the frame of their body (N,) (-1 = miss: left as is)."""
        p_body = p_world.copy()
        moved = (body >= 0) & self.moved[np.maximum(body, 0)]
        if moved.any():
            T = self.poses[body[moved]]
            q = p_world[moved] - T[:, :3, 3]
            p_body[moved] = np.einsum("nji,nj->ni", T[:, :3, :3], q)  # R^T (p - t)
        return p_body

    def cast(
        self,
        origins: np.ndarray,
        directions: np.ndarray,
        dynamic_rays: np.ndarray | None = None,
        body_points: bool = True,
    ) -> Hits:
        """Cast rays from `origins` (3,) or (..., 3) along `directions` (..., 3), world frame;
        results have the rays' leading shape.

        body_points: also express the hit points in their bodies' frames (point_body; else None).
        dynamic_rays: optional (...,) bool of the rays that may hit a moving body (e.g. pixels
        inside the projected bounds of the moving bodies); the others skip that scene.
        """
        shape = directions.shape[:-1]
        d = np.ascontiguousarray(directions, np.float32).reshape(-1, 3)
        o = np.broadcast_to(np.asarray(origins, np.float32), directions.shape).reshape(-1, 3)
        rays = np.concatenate([o, d], axis=1)
        a = self.static.cast_rays(o3d.core.Tensor(rays), nthreads=0)
        t_hit = a["t_hit"].numpy()
        normal = a["primitive_normals"].numpy()
        hit = np.isfinite(t_hit)
        prim = np.where(hit, a["primitive_ids"].numpy(), 0).astype(np.int64)
        body = np.where(hit, self.static_owner[prim] if len(self.static_owner) else -1, -1)
        if len(self.dynamic_index):
            idx = (
                np.arange(len(d)) if dynamic_rays is None else np.flatnonzero(dynamic_rays.ravel())
            )
            if idx.size:
                b = self.dynamic.cast_rays(o3d.core.Tensor(rays[idx]), nthreads=0)
                t_d = b["t_hit"].numpy()
                closer = t_d < t_hit[idx]
                j = idx[closer]
                t_hit[j] = t_d[closer]
                normal[j] = b["primitive_normals"].numpy()[closer]
                body[j] = self.dynamic_index[b["geometry_ids"].numpy()[closer].astype(np.int64)]
        hit = body >= 0
        p_world = o + d * np.where(hit, t_hit, 0.0)[:, None]
        p_body = self.to_body(p_world, body) if body_points else None
        return Hits(
            t_hit.reshape(shape),
            body.reshape(shape),
            p_world.reshape(*shape, 3),
            None if p_body is None else p_body.reshape(*shape, 3),
            normal.reshape(*shape, 3),
        )


def _unit(v) -> np.ndarray:
    v = np.asarray(v, np.float64)
    return v / np.linalg.norm(v)
