"""Procedural streets: the route, its ground, road furniture, buildings and traffic, as a World.

Everything is laid out in route coordinates (arc length s, lateral offset, + to the left) and
then placed in the world. Ground height is a smooth undulation along the route plus roughness off
the road (non-degenerate geometry for LiDAR odometry); buildings are yawed boxes; the ego drives
the right lane. Same seed and config give the same world.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from evmoseg.sim import meshes
from evmoseg.sim.config import SimConfig
from evmoseg.sim.trajectory import (
    RATE_HZ,
    Route,
    linear_track,
    make_route,
    route_track,
    speed_profile,
)
from evmoseg.sim.world import Body, Material, World

LANE_M = 1.75  # lateral offset of lane centres
EGO_START_S = 15.0
LOOKAHEAD_M = 90.0
CAR_LENGTH_M = 4.4  # mean length of a moving car
HEAVY_LENGTH_M = (9.0, 12.0)  # buses and trucks


def camera_mount(cfg: SimConfig) -> np.ndarray:
    """T_vehicle_cam: camera z forward (vehicle x), x right (-y), y down (-z), pitched down."""
    c = cfg.camera
    a = np.deg2rad(c.pitch_down_deg)
    # columns: camera axes in vehicle coordinates
    R = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    pitch = np.array([[1.0, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    T = np.eye(4)
    T[:3, :3] = R @ pitch  # rotating about camera x tilts the optical axis down
    T[:3, 3] = [c.mount_forward_m, 0.0, c.mount_height_m]
    return T


def lidar_mount() -> np.ndarray:
    """T_vehicle_lidar: VLP-16 on the roof, 0.45 m above the camera, vehicle axes, 1 deg yaw."""
    a = np.deg2rad(1.0)
    T = np.eye(4)
    T[:3, :3] = [[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]]
    T[:3, 3] = [0.6, 0.0, 1.85]
    return T


@dataclass
class _Ground:
    """Height of the terrain: smooth along the route, rough away from the paved area."""

    route: Route
    tree: cKDTree
    phases: np.ndarray
    amplitude: float

    def along(self, s: np.ndarray) -> np.ndarray:
        a, (p1, p2, p3) = self.amplitude, self.phases
        return a * (
            0.6 * np.sin(2 * np.pi * s / 140 + p1)
            + 0.3 * np.sin(2 * np.pi * s / 55 + p2)
            + 0.1 * np.sin(2 * np.pi * s / 23 + p3)
        )

    def nearest_s(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        dist, idx = self.tree.query(np.column_stack([np.ravel(x), np.ravel(y)]))
        return self.route.s[idx].reshape(np.shape(x)), dist.reshape(np.shape(x))

    def height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Paved height (no roughness) at world (x, y): what wheels and feet follow."""
        s, _ = self.nearest_s(x, y)
        return self.along(s)


class _Builder:
    def __init__(self, cfg: SimConfig, duration_s: float, seed: int):
        self.cfg, self.st = cfg, cfg.street
        self.rng = np.random.default_rng(seed)
        self.duration_s = duration_s
        self.bodies: list[Body] = []
        self.next_id = 1
        self.gaps: list[tuple[float, float]] = []  # route s intervals kept free (side streets)

    def add(self, label, mesh, material, moving=False, track=None, pose=None) -> Body:
        body = Body(
            self.next_id,
            label,
            mesh[0],
            mesh[1],
            material,
            moving=moving,
            track=track,
            pose=np.eye(4) if pose is None else pose,
        )
        self.bodies.append(body)
        self.next_id += 1
        return body

    def mat(self, albedo, pattern="noise", scale=0.5, contrast=0.5) -> Material:
        return Material(
            float(albedo), pattern, float(scale), float(contrast), int(self.rng.integers(1 << 30))
        )

    def count(self, per_100m: float, length: float) -> int:
        return int(self.rng.poisson(max(per_100m * length / 100.0, 0.0)))

    # --- layout ---------------------------------------------------------------------------------
    def build(self) -> World:
        st, rng = self.st, self.rng
        ego_v = speed_profile(rng, self.duration_s, st.cruise_mps, st.stop_prob_per_s)
        ego_s = EGO_START_S + np.concatenate([[0.0], np.cumsum(ego_v[1:]) / RATE_HZ])
        length = float(ego_s[-1]) + LOOKAHEAD_M
        self.route = make_route(rng, length, st.turn_prob, st.turn_radius_m, st.straight_m)
        self.ground = _Ground(
            self.route, cKDTree(self.route.xy), rng.uniform(0, 2 * np.pi, 3), st.undulation_m
        )
        self.ego_s = ego_s
        self.traffic_area = (EGO_START_S - 10.0, length)
        self._crossings()
        self._terrain()
        self._roadway()
        for side in (-1.0, 1.0):
            self._buildings(side)
            self._furniture(side)
            self._parked(side)
        self._traffic()
        ego = route_track(
            self.route, ego_s, -LANE_M, self.ground.height, suspension=(0.02, 0.015), rng=rng
        )
        return World(
            self.bodies,
            ego,
            camera_mount(self.cfg),
            lidar_mount(),
            self.duration_s,
            moving_min_speed_mps=self.cfg.moving_min_speed_mps,
            moving_window_s=self.cfg.moving_window_s,
        )

    def _crossings(self) -> None:
        """Pick where crossing traffic passes in front of the ego; keep those spots free."""
        lo, hi = EGO_START_S + 25.0, float(self.ego_s[-1]) + 20.0
        n = self.count(self.st.crossing_per_100m + self.st.crossing_pedestrians_per_100m, hi - lo)
        self.crossing_s = np.sort(self.rng.uniform(lo, hi, n)) if hi > lo else np.zeros(0)
        self.crossing_is_car = self.rng.random(
            len(self.crossing_s)
        ) < self.st.crossing_per_100m / max(
            self.st.crossing_per_100m + self.st.crossing_pedestrians_per_100m, 1e-9
        )
        self.gaps = [(s - 7.0, s + 7.0) for s in self.crossing_s]

    def _free(self, s0: float, s1: float) -> bool:
        return all(s1 < a or s0 > b for a, b in self.gaps)

    def _terrain(self) -> None:
        xy = self.route.xy
        lo, hi = xy.min(0) - 60.0, xy.max(0) + 60.0
        xs = np.arange(lo[0], hi[0] + 1.0, 1.0)
        ys = np.arange(lo[1], hi[1] + 1.0, 1.0)
        X, Y = np.meshgrid(xs, ys)
        s, dist = self.ground.nearest_s(X, Y)
        paved = self.st.road_half_width_m + self.st.sidewalk_m
        rough = self.rng.normal(0.0, self.st.roughness_m, X.shape)
        # under the paved strip the terrain sits just below the road surface
        off = np.clip((dist - paved) / 3.0, 0.0, 1.0)
        Z = self.ground.along(s) - 0.05 + off * (rough + 0.02 * (dist - paved).clip(0, 20) / 20)
        self.add("ground", meshes.heightfield(xs, ys, Z), self.mat(0.45, "noise", 0.8, 0.6))

    def _offset_line(self, idx: np.ndarray, lateral: float, dz: float) -> np.ndarray:
        """(N, 3) route stations idx shifted `lateral` m to the left, `dz` above the paving."""
        r = self.route
        xy, h = r.xy[idx], r.heading[idx]
        z = self.ground.along(r.s[idx]) + dz
        return np.column_stack([xy + lateral * np.stack([-np.sin(h), np.cos(h)], axis=1), z])

    def _ribbon(
        self, left: float, right: float, dz: float, idx: np.ndarray | None = None
    ) -> meshes.Mesh:
        """A flat strip along the route between two lateral offsets (every 2nd station)."""
        idx = np.arange(0, len(self.route.s), 2) if idx is None else idx
        return meshes.ribbon(self._offset_line(idx, right, dz), self._offset_line(idx, left, dz))

    def _wall(self, lateral: float, z0: float, z1: float) -> meshes.Mesh:
        """A vertical strip along the route at one lateral offset (the kerb face)."""
        idx = np.arange(0, len(self.route.s), 2)
        return meshes.ribbon(
            self._offset_line(idx, lateral, z0), self._offset_line(idx, lateral, z1)
        )

    def _roadway(self) -> None:
        w, sw = self.st.road_half_width_m, self.st.sidewalk_m
        self.add("road", self._ribbon(w, -w, 0.0), self.mat(0.28, "road", 0.3, 0.35))
        for side in (-1.0, 1.0):
            self.add(
                "sidewalk",
                self._ribbon(*sorted((side * (w + sw), side * w))[::-1], 0.15),
                self.mat(0.55, "noise", 0.4, 0.4),
            )
            self.add("kerb", self._wall(side * w, 0.0, 0.15), self.mat(0.65, "noise", 0.2, 0.2))
        # markings: dashed centre line, solid lane edges; slightly above the road
        dashes = []
        for s0 in np.arange(0.0, self.route.length - 3.0, 9.0):
            i0, i1 = np.searchsorted(self.route.s, [s0, s0 + 3.0])
            dashes.append(self._ribbon(0.08, -0.08, 0.01, np.arange(i0, i1 + 1)))
        for lat in (-(w - 2.2), w - 2.2):
            dashes.append(self._ribbon(lat + 0.08, lat - 0.08, 0.01))
        self.add("marking", meshes.merge(*dashes), self.mat(0.9, "marking", 0.2, 0.1))

    def _place(self, s: float, lateral: float, yaw_offset: float = 0.0) -> np.ndarray:
        """T_world_body for a static object at route (s, lateral), on the paved height."""
        xy, h = self.route.at(np.array([s]), lateral)
        T = np.eye(4)
        yaw = h[0] + yaw_offset
        T[:3, :3] = [[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]]
        T[:3, 3] = [xy[0, 0], xy[0, 1], self.ground.along(np.array([s]))[0]]
        return T

    def _clear_of_road(self, T: np.ndarray, half_x: float, half_y: float, margin: float) -> bool:
        corners = np.array([[sx * half_x, sy * half_y, 0, 1] for sx in (-1, 1) for sy in (-1, 1)])
        pts = (corners @ T.T)[:, :2]
        dist, _ = self.ground.tree.query(pts)
        centre = self.ground.tree.query(T[:2, 3])[0]
        return bool(dist.min() > margin and centre > margin)

    def _buildings(self, side: float) -> None:
        st, rng = self.st, self.rng
        edge = st.road_half_width_m + st.sidewalk_m
        s = rng.uniform(0.0, 5.0)
        while s < self.route.length:
            width = rng.uniform(*st.building_width_m)
            depth = rng.uniform(8.0, 15.0)
            height = rng.uniform(*st.building_height_m)
            lateral = side * (edge + rng.uniform(*st.setback_m) + depth / 2)
            if self._free(s - 2.0, s + width + 2.0):
                T = self._place(s + width / 2, lateral, rng.uniform(-0.14, 0.14))
                if self._clear_of_road(T, width / 2, depth / 2, edge - 0.5):
                    mesh = meshes.box((width, depth, height), (0.0, 0.0, height / 2 - 0.3))
                    albedo = rng.uniform(0.35, 0.8)
                    self.add(
                        "building",
                        mesh,
                        self.mat(albedo, "facade", rng.uniform(0.3, 1.0), 0.5),
                        pose=T,
                    )
            s += width + rng.uniform(*st.building_gap_m)

    def _furniture(self, side: float) -> None:
        st, rng = self.st, self.rng
        lat = side * (st.road_half_width_m + 0.6)
        for s in rng.uniform(
            0.0, self.route.length, self.count(st.poles_per_100m, self.route.length)
        ):
            if not self._free(s - 1.0, s + 1.0):
                continue
            T = self._place(s, lat, rng.uniform(0, np.pi))
            h = rng.uniform(3.0, 6.0)
            parts = [meshes.box((0.14, 0.14, h), (0, 0, h / 2 + 0.15))]
            label = "pole"
            if rng.random() < 0.4:
                parts.append(meshes.box((0.05, 0.7, 0.7), (0.08, 0, h * 0.75)))
                label = "sign"
            self.add(
                label,
                meshes.merge(*parts),
                self.mat(rng.uniform(0.3, 0.8), "noise", 0.2, 0.3),
                pose=T,
            )
        edge = st.road_half_width_m + st.sidewalk_m
        for s in rng.uniform(
            0.0, self.route.length, self.count(st.vegetation_per_100m, self.route.length)
        ):
            if not self._free(s - 2.0, s + 2.0):
                continue
            T = self._place(s, side * (edge - 0.8), rng.uniform(0, np.pi))
            parts = []
            if rng.random() < 0.5:  # tree: trunk and a canopy of jittered boxes
                parts.append(meshes.box((0.3, 0.3, 2.5), (0, 0, 1.4)))
                for _ in range(5):
                    c = rng.normal(0, 0.6, 3) + [0, 0, 3.5]
                    parts.append(
                        meshes.box(tuple(rng.uniform(0.8, 1.8, 3)), c, rng.uniform(0, np.pi))
                    )
            else:  # bush
                for _ in range(4):
                    c = rng.normal(0, 0.4, 3) * [1, 1, 0.3] + [0, 0, 0.6]
                    parts.append(
                        meshes.box(tuple(rng.uniform(0.4, 1.0, 3)), c, rng.uniform(0, np.pi))
                    )
            self.add(
                "vegetation",
                meshes.merge(*parts),
                self.mat(rng.uniform(0.2, 0.45), "foliage", 0.15, 0.8),
                pose=T,
            )

    def _car_mesh(self, length: float, width: float) -> meshes.Mesh:
        return meshes.merge(
            meshes.box((length, width, 0.85), (0, 0, 0.3 + 0.425)),
            meshes.box((length * 0.5, width * 0.9, 0.55), (-0.05 * length, 0, 1.15 + 0.275)),
        )

    def _parked(self, side: float) -> None:
        st, rng = self.st, self.rng
        lat = side * (st.road_half_width_m - 1.1)
        for s in rng.uniform(
            0.0, self.route.length, self.count(st.parked_per_100m, self.route.length)
        ):
            if not self._free(s - 3.0, s + 3.0):
                continue
            T = self._place(s, lat, rng.normal(0, 0.03) + (0 if rng.random() < 0.5 else np.pi))
            mesh = self._car_mesh(rng.uniform(3.8, 4.8), rng.uniform(1.7, 1.9))
            self.add("car", mesh, self.mat(rng.uniform(0.15, 0.85), "car", 0.4, 0.3), pose=T)

    # --- traffic --------------------------------------------------------------------------------
    def _traffic(self) -> None:
        st, rng = self.st, self.rng
        n_t = len(self.ego_s)
        t = np.arange(n_t) / RATE_HZ
        span = self.traffic_area[1] - self.traffic_area[0]
        # same direction: ahead of the ego in its lane, a car's centre never closer than 9 m
        for _ in range(max(self.count(st.same_dir_per_100m, span), 0)):
            gap = rng.uniform(*st.follower_gap_m)
            # drawn only when asked for, so that worlds without heavy vehicles stay as they were
            heavy = st.heavy_share > 0 and rng.random() < st.heavy_share
            if rng.random() < st.ego_speed_follower_prob:
                s = self.ego_s + gap
            else:
                v = speed_profile(rng, self.duration_s, st.cruise_mps, st.stop_prob_per_s * 0.5)
                s = self.ego_s[0] + gap + np.concatenate([[0.0], np.cumsum(v[1:]) / RATE_HZ])
                s = np.maximum(s, self.ego_s + 9.0)
                s = np.maximum.accumulate(s)
            self._driver(s, -LANE_M, 1.0, "bus" if heavy else "car")
        # oncoming: opposite lane, entering from far ahead at staggered times
        for _ in range(self.count(st.oncoming_per_100m, span)):
            v = rng.uniform(*st.cruise_mps) * rng.uniform(0.8, 1.2)
            s0 = rng.uniform(self.ego_s[0] + 20.0, self.traffic_area[1])
            self._driver(s0 - v * t, LANE_M, -1.0, "car")
        for _ in range(self.count(st.cyclists_per_100m, span)):
            v = rng.uniform(3.5, 6.0)
            s = self.ego_s[0] + rng.uniform(10.0, 60.0) + v * t
            s = np.maximum.accumulate(np.maximum(s, self.ego_s + 6.0))
            self._driver(s, -(st.road_half_width_m - 2.6), 1.0, "cyclist")
        # pedestrians walking along the sidewalks
        edge = st.road_half_width_m + st.sidewalk_m / 2
        for _ in range(self.count(st.pedestrians_per_100m, span) * 2):
            side = rng.choice([-1.0, 1.0])
            v = rng.uniform(0.9, 1.7) * rng.choice([-1.0, 1.0])
            s = rng.uniform(*self.traffic_area) + v * t
            self._walker(s, side * edge + rng.normal(0, 0.4))
        # crossing cars and pedestrians, timed to pass in front of the ego
        for s_c, is_car in zip(self.crossing_s, self.crossing_is_car, strict=True):
            self._crosser(float(s_c), bool(is_car))

    def _driver(self, s: np.ndarray, lateral: float, direction: float, kind: str) -> None:
        """An actor of `kind` (car, bus, cyclist) whose centre follows route positions s; a bus
        sits further on by its extra half length, so that its rear is where a car's would be."""
        rng = self.rng
        if kind == "car":
            mesh = self._car_mesh(rng.uniform(3.8, 5.0), rng.uniform(1.7, 2.0))
            mat = self.mat(rng.uniform(0.15, 0.9), "car", 0.4, 0.3)
        elif kind == "bus":  # a box body above the wheels, with a roof box
            length = rng.uniform(*HEAVY_LENGTH_M)
            s = s + direction * (length - CAR_LENGTH_M) / 2
            mesh = meshes.merge(
                meshes.box((length, 2.5, 2.6), (0, 0, 0.35 + 1.3)),
                meshes.box((length * 0.95, 2.4, 0.4), (-0.02 * length, 0, 2.95 + 0.2)),
            )
            mat = self.mat(rng.uniform(0.2, 0.9), "car", 0.6, 0.35)
        else:
            mesh = meshes.merge(
                meshes.box((1.7, 0.15, 0.7), (0, 0, 0.35)),
                meshes.box((0.4, 0.4, 0.8), (-0.1, 0, 1.2)),
            )
            mat = self.mat(rng.uniform(0.2, 0.7), "person", 0.2, 0.5)
        track = route_track(
            self.route,
            np.clip(s, 0, self.route.length),
            lateral,
            self.ground.height,
            direction=direction,
            suspension=(0.02, 0.015),
            rng=rng,
        )
        self.add(kind, mesh, mat, moving=True, track=track)

    def _person_mesh(self) -> meshes.Mesh:
        h = self.rng.uniform(1.55, 1.9)
        return meshes.merge(
            meshes.box((0.3, 0.45, h * 0.5), (0, 0, h * 0.25)),
            meshes.box((0.3, 0.5, h * 0.38), (0, 0, h * 0.69)),
            meshes.box((0.22, 0.2, h * 0.12), (0, 0, h * 0.94)),
        )

    def _walker(self, s: np.ndarray, lateral: float) -> None:
        direction = 1.0 if s[-1] >= s[0] else -1.0
        s = np.clip(s, 0, self.route.length)
        track = route_track(
            self.route, s if direction > 0 else s, lateral, self.ground.height, direction=direction
        )
        self.add(
            "pedestrian",
            self._person_mesh(),
            self.mat(self.rng.uniform(0.15, 0.8), "person", 0.15, 0.5),
            moving=True,
            track=track,
        )

    def _crosser(self, s_c: float, is_car: bool) -> None:
        rng = self.rng
        # when does the ego come within 15-35 m of the crossing point?
        lead = rng.uniform(15.0, 35.0)
        i = int(np.searchsorted(self.ego_s, s_c - lead))
        if i >= len(self.ego_s):
            return
        t_cross = i / RATE_HZ
        speed = rng.uniform(5.0, 9.0) if is_car else rng.uniform(1.1, 1.8)
        half = (
            (self.st.road_half_width_m + self.st.sidewalk_m + 12.0)
            if is_car
            else (self.st.road_half_width_m + 1.0)
        )
        side = rng.choice([-1.0, 1.0])
        xy, h = self.route.at(np.array([s_c]), side * half)
        heading = h[0] - side * np.pi / 2  # towards the other side
        # start early enough to reach the ego's lane around t_cross
        t_start = max(0.0, t_cross - (half - LANE_M) / speed)
        track = linear_track(xy[0], heading, speed, t_start, self.duration_s, self.ground.height)
        if is_car:
            mesh = self._car_mesh(rng.uniform(3.8, 5.0), rng.uniform(1.7, 2.0))
            self.add("car", mesh, self.mat(rng.uniform(0.15, 0.9), "car", 0.4, 0.3), True, track)
        else:
            self.add(
                "pedestrian",
                self._person_mesh(),
                self.mat(rng.uniform(0.15, 0.8), "person", 0.15, 0.5),
                True,
                track,
            )


def build_world(cfg: SimConfig, duration_s: float, seed: int) -> World:
    """The world of one sequence: `duration_s` of ego motion (warm-up included) from `seed`."""
    return _Builder(cfg, duration_s, seed).build()
