"""One pass over a sequence's LiDAR scans: KISS-ICP on every point and, with motion masks, a
twin instance on the points off the moving objects.

The masked twin drops the points that the motion mask of the window covering the time the
camera's view was swept marks as moving (applications.lidar_filter), carried from scan to scan
by the object memory. On the simulator's drives the GT point labels count what the filter
removed (DynamicPointCounts).
"""

from __future__ import annotations

import logging
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from applications.lidar_export import export_scans, kept_scan
from applications.lidar_filter import dynamic_points_in, project_to_camera
from applications.lidar_labels import GtLidarLabels
from applications.masks import MotionMasks
from applications.object_memory import ObjectMemory
from applications.odometry.config import OdometryConfig
from applications.odometry.dynamic_points import DynamicPointCounts
from applications.odometry.lidar_odometry import LidarOdometry, LidarTrajectory
from evmoseg.data.lidar import LidarScan
from evmoseg.errors import DataError

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class LidarRuns:
    """One pass of the scans: the raw and the mask-filtered KISS-ICP runs (masked is None
    without masks), wall seconds of each (the masked one includes projection and filtering),
    of reading the scans, the scan count, scans that had no covering mask, the GT counts, the
    flags (scans too sparse to register), and with masks and export.enabled the points the
    masked run got per scan (np.packbits of the (N,) bool, for export_lidar)."""

    raw: LidarTrajectory
    masked: LidarTrajectory | None
    raw_s: float
    masked_s: float
    read_s: float
    scans: int
    scans_without_mask: int
    counts: DynamicPointCounts | None
    flags: tuple[str, ...] = ()
    kept: tuple[np.ndarray, ...] | None = None


def run_lidar(
    seq,
    reader,
    T_camRect0_lidar: np.ndarray,
    masks: MotionMasks | None,
    cfg: OdometryConfig,
    progress: bool = True,
) -> LidarRuns:
    """KISS-ICP over the scans of `reader` covering `seq` (one graph window of margin each
    side), raw and, with `masks`, mask-filtered (T_camRect0_lidar (4, 4) projects the points
    into the camera)."""
    raw = LidarOdometry(cfg.lidar)
    masked = LidarOdometry(cfg.lidar) if masks is not None else None
    memory = ObjectMemory(cfg.dynamic_filter.memory, cfg.dynamic_filter.objects)
    labels = GtLidarLabels.find(seq.path) if masks is not None else None
    counts = DynamicPointCounts() if labels is not None else None
    K, resolution = seq.calibration.K_rect0, seq.resolution
    raw_s = masked_s = read_s = 0.0
    n_scans = without_mask = 0
    kept: list[np.ndarray] | None = [] if masked is not None and cfg.export.enabled else None
    scans = reader.scans(*_time_range(seq, cfg))
    total = getattr(reader, "num_scans", None)
    t_read = time.perf_counter()

    def register_raw(scan: LidarScan) -> float:
        t0 = time.perf_counter()
        raw.register(scan.points, scan.t_point_us, scan.t_us)
        return time.perf_counter() - t0

    # the raw run registers each scan in a second thread while this one filters it for the
    # masked run (KISS-ICP's C++ releases the GIL)
    with ThreadPoolExecutor(1, "evmoseg-raw-icp") as pool:
        for scan in tqdm(scans, total=total, desc=f"{seq.name} lidar", disable=not progress):
            read_s += time.perf_counter() - t_read
            n_scans += 1
            raw_done = pool.submit(register_raw, scan)
            if masked is not None:
                t0 = time.perf_counter()
                proj = project_to_camera(
                    scan.points, T_camRect0_lidar, K, resolution, cfg.dynamic_filter.min_depth_m
                )
                view_us = _view_time_us(scan, proj.in_view)
                mask = masks.covering(view_us, cfg.dynamic_filter.window_us)
                if mask is None:
                    without_mask += 1
                    moving = np.zeros(scan.num_points, bool)
                else:
                    moving = _moving(proj, mask, masks, cfg, resolution)
                moving = memory.update(scan.points, moving, proj.in_view)
                keep = ~moving
                if kept is not None:
                    kept.append(np.packbits(keep))
                times = None if scan.t_point_us is None else scan.t_point_us[keep]
                masked.register(scan.points[keep], times, scan.t_us)
                masked_s += time.perf_counter() - t0
                gt = _gt_labels(labels, scan)
                if gt is not None:
                    counts.add(gt, moving, proj.in_view)
            raw_s += raw_done.result()
            t_read = time.perf_counter()
    if n_scans == 0:
        raise DataError(reader.path, "no LiDAR scans within the sequence's time range")
    if without_mask:
        log.info("%d of %d scans had no covering mask (not filtered)", without_mask, n_scans)
    flags = []
    for run, name in ((raw, "lidar"), (masked, "lidar_masked")):
        if run is not None and run.trajectory().skipped_us:
            skipped = run.trajectory().skipped_us
            flags.append(
                f"{name}: {len(skipped)} scans with fewer than {cfg.lidar.min_points} "
                f"points were not registered (first at {skipped[0]} us)"
            )
    return LidarRuns(
        raw=raw.trajectory(),
        masked=masked.trajectory() if masked is not None else None,
        raw_s=raw_s,
        masked_s=masked_s,
        read_s=read_s,
        scans=n_scans,
        scans_without_mask=without_mask,
        counts=counts,
        flags=tuple(flags),
        kept=tuple(kept) if kept is not None else None,
    )


def export_lidar(seq, reader, lidar: LidarRuns, cfg: OdometryConfig, out_dir: Path):
    """Export (cfg.export, applications.lidar_export) the scans the mask-filtered KISS-ICP got
    (all scans without masks), read again from `reader`; the ExportedScans, or None."""
    if not cfg.export.enabled:
        return export_scans((), out_dir, cfg.export)  # removes an earlier export
    scans = reader.scans(*_time_range(seq, cfg))
    if lidar.kept is None:
        return export_scans((kept_scan(scan) for scan in scans), out_dir, cfg.export)

    filtered = (
        kept_scan(scan, np.unpackbits(bits, count=scan.num_points).astype(bool))
        for scan, bits in zip(scans, lidar.kept, strict=True)  # the same scans as the pass
    )
    return export_scans(filtered, out_dir, cfg.export)


def _time_range(seq, cfg: OdometryConfig) -> tuple[int, int]:
    """The scans' time range: the sequence with one graph window of margin each side."""
    margin_us = int(cfg.graph.window_s * 1e6)
    return seq.start_us - margin_us, seq.end_us + margin_us


def _moving(proj, mask: np.ndarray, masks: MotionMasks, cfg: OdometryConfig, resolution):
    try:
        return dynamic_points_in(proj, mask, cfg.dynamic_filter, resolution)
    except ValueError as e:
        raise DataError(Path(masks.name), str(e)) from e


def _gt_labels(labels: GtLidarLabels | None, scan: LidarScan) -> np.ndarray | None:
    """The scan's GT point labels, or None (real data, or a scan without labels: logged, the
    scan is not counted)."""
    if labels is None:
        return None
    try:
        return labels.labels(scan.t_us, scan.num_points)
    except DataError as e:
        log.warning("%s: scan not scored", e)
        return None


def _view_time_us(scan: LidarScan, in_view: np.ndarray) -> int:
    """When the LiDAR swept the camera's view: the median per-point time of the in-view points
    (a spinning LiDAR crosses the camera's field of view during a fraction of its sweep), else
    the scan stamp."""
    if scan.t_point_us is None or not in_view.any():
        return scan.t_us
    return int(np.median(scan.t_point_us[in_view]))
