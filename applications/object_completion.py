"""Completion of partly masked objects in a LiDAR scan (used by lidar_filter).

A motion mask from the network often covers only part of a moving object (its recall is ~0.7 per
pixel), so only part of the object's points are removed and the rest stays in the map as a
ghost. The points above the ground are grouped into Euclidean clusters (points closer than
radius_m are linked); a cluster of which at least min_seed_fraction of the points were masked is
removed whole. Walls and rows of parked cars that a masked object touches keep their unmasked
points, as the masked points are a small part of such a cluster.

The ground would link every object to every other, so only points more than clearance_m above
the local ground take part: the lowest of the candidate points (those in the camera's view) in
the cells (ground_cell_m square, x-y in the LiDAR frame, z up) within one cell, a bound that
holds under objects too (their cell neighbours see the road beside them).
"""

from __future__ import annotations

import numpy as np
from pydantic import Field
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from evmoseg.config import Config


class ObjectCompletionConfig(Config):
    """Removal of whole objects of which the motion mask covered a part (off when radius_m = 0).

    radius_m: points closer than this are one object (the VLP-16's 2 deg ring spacing is 0.7 m
    at 20 m); min_seed_fraction: a cluster goes when at least this fraction of it was masked
    (0.6 m and 0.5: the best trade of removed against lost points on the synthetic validation
    split); clearance_m: only points this far above the local ground are clustered;
    ground_cell_m: x-y cell of the local ground estimate.
    """

    radius_m: float = Field(0.6, ge=0)
    min_seed_fraction: float = Field(0.5, gt=0, le=1)
    clearance_m: float = Field(0.3, ge=0)
    ground_cell_m: float = Field(1.0, gt=0)


def height_above_ground(points_lidar: np.ndarray, cell_m: float) -> np.ndarray:
    """(N,) metres above the lowest point of the x-y cells within one cell of each point.

    points_lidar: (N, 3) finite, LiDAR frame (z up), metres."""
    if len(points_lidar) == 0:
        return np.zeros(0)
    cells = np.floor(points_lidar[:, :2] / cell_m).astype(np.int64)  # (N, 2)
    # a row-major code of the cell indices, with a free cell around each: neighbours are +-1
    # and +-stride, and the sorted codes of the occupied cells can be searched
    cells -= cells.min(axis=0) - 1
    stride = cells[:, 1].max() + 2
    codes, inverse = np.unique(cells[:, 0] * stride + cells[:, 1], return_inverse=True)
    z_min = np.full(len(codes), np.inf)
    np.minimum.at(z_min, inverse, points_lidar[:, 2])
    block_min = z_min.copy()
    for offset in (-stride - 1, -stride, -stride + 1, -1, 1, stride - 1, stride, stride + 1):
        j = np.clip(np.searchsorted(codes, codes + offset), 0, len(codes) - 1)
        found = codes[j] == codes + offset
        block_min[found] = np.minimum(block_min[found], z_min[j[found]])
    return points_lidar[:, 2] - block_min[inverse]


def object_clusters(
    points_lidar: np.ndarray, members: np.ndarray, cfg: ObjectCompletionConfig
) -> tuple[np.ndarray, np.ndarray]:
    """(idx (M,) int64, cluster (M,) int64): the finite member points more than cfg.clearance_m
    above the local ground and the Euclidean cluster of each (points closer than cfg.radius_m
    are linked). points_lidar: (N, 3) LiDAR frame, metres; members: (N,) bool."""
    points_lidar = np.asarray(points_lidar, np.float64).reshape(-1, 3)
    idx = np.flatnonzero(np.isfinite(points_lidar).all(axis=1) & np.asarray(members, bool))
    idx = idx[height_above_ground(points_lidar[idx], cfg.ground_cell_m) > cfg.clearance_m]
    if len(idx) == 0 or cfg.radius_m <= 0:
        return idx, np.arange(len(idx))
    pairs = cKDTree(points_lidar[idx]).query_pairs(cfg.radius_m, output_type="ndarray")
    graph = coo_matrix(
        (np.ones(len(pairs), np.int8), (pairs[:, 0], pairs[:, 1])), shape=(len(idx), len(idx))
    )
    return idx, connected_components(graph, directed=False)[1].astype(np.int64)


def complete_objects(
    points_lidar: np.ndarray,
    seeds: np.ndarray,
    candidates: np.ndarray,
    cfg: ObjectCompletionConfig,
) -> np.ndarray:
    """(N,) bool: the seeds plus the candidate points of every cluster mostly made of seeds.

    points_lidar: (N, 3) LiDAR frame, metres (non-finite points never join); seeds: (N,) bool
    masked points; candidates: (N,) bool points that may be added (e.g. those in the camera's
    view). Seeds stay True whatever their cluster. With cfg.radius_m = 0 the seeds are returned.
    """
    points_lidar = np.asarray(points_lidar, np.float64).reshape(-1, 3)
    candidates = np.asarray(candidates, bool)
    out = np.asarray(seeds, bool).copy()
    finite = np.isfinite(points_lidar).all(axis=1)
    if cfg.radius_m <= 0 or not (out & finite).any():
        return out
    idx, cluster = object_clusters(points_lidar, candidates | out, cfg)
    if len(idx) == 0:
        return out
    seed_count = np.bincount(cluster, weights=out[idx], minlength=cluster.max() + 1)
    size = np.bincount(cluster, minlength=cluster.max() + 1)
    whole = seed_count >= cfg.min_seed_fraction * size
    out[idx[whole[cluster] & candidates[idx]]] = True
    return out
