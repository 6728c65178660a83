"""Events-only odometry: the pose net's window motions, chained, from a segmentation folder.

`python -m evmoseg.segment` (or `segment_sequence`) writes OUT/S/segmentation/odometry_events.txt:
TUM poses T_world_camRect0 at the sequence start and at every window end (10 Hz for 100 ms
windows), the window motions T_t0_t1 chained. The folder counts as finished once done.json
exists. This reader keeps rows with NaN or inf (a diverged network) so that the pipeline can
flag the affected windows instead of rejecting the whole source.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from evmoseg.errors import DataError

log = logging.getLogger(__name__)

EVENTS_ODOMETRY_FILE = "odometry_events.txt"


@dataclass(frozen=True)
class EventsTrajectory:
    """t_us (N,) int64 window ends (the first is the sequence start), T_world_cam (N, 4, 4)
    camRect0 poses (rows may be NaN where the network diverged), path: the file read."""

    t_us: np.ndarray
    T_world_cam: np.ndarray
    path: Path

    def __len__(self) -> int:
        return len(self.t_us)


def segmentation_dir(results: str | Path, seq_name: str) -> Path:
    """RESULTS/S/segmentation, where `python -m evmoseg.segment` writes sequence S."""
    return Path(results) / seq_name / "segmentation"


def is_finished(seg_dir: Path) -> bool:
    """Whether `seg_dir` holds a finished segmentation run with its events odometry."""
    return (seg_dir / "done.json").is_file() and (seg_dir / EVENTS_ODOMETRY_FILE).is_file()


def read_events_odometry(path: str | Path) -> EventsTrajectory:
    """The events odometry TUM file at `path` (t_s x y z qx qy qz qw per row).

    Raises DataError naming the file when it is missing, malformed, has fewer than 2 rows or
    non-increasing times; non-finite pose values are kept as NaN poses.
    """
    path = Path(path)
    if not path.is_file():
        raise DataError(path, "events odometry file not found")
    try:
        data = np.loadtxt(path, comments="#", ndmin=2)
    except ValueError as e:
        raise DataError(path, f"not a TUM trajectory ({e})") from e
    if data.shape[0] < 2 or data.shape[1] != 8:
        raise DataError(path, f"need >= 2 TUM rows of 8 columns, got shape {data.shape}")
    if not np.isfinite(data[:, 0]).all():
        raise DataError(path, "timestamps contain NaN or inf")
    t_us = np.round(data[:, 0] * 1e6).astype(np.int64)
    if np.any(np.diff(t_us) <= 0):
        raise DataError(path, "timestamps are not strictly increasing")
    T = np.full((len(data), 4, 4), np.nan)
    finite = np.isfinite(data[:, 1:]).all(axis=1)
    finite &= np.linalg.norm(np.where(np.isfinite(data[:, 4:]), data[:, 4:], 0), axis=1) > 0
    T[finite] = np.eye(4)
    T[finite, :3, :3] = Rotation.from_quat(data[finite, 4:8]).as_matrix()
    T[finite, :3, 3] = data[finite, 1:4]
    if not finite.all():
        log.warning("%s: %d of %d poses are not finite", path, (~finite).sum(), len(finite))
    return EventsTrajectory(t_us, T, path)
