"""Events-only odometry: the pose net's window motions, chained, from a segmentation folder.

`python -m evmoseg.segment` (or `segment_sequence`) writes OUT/S/segmentation/odometry_events.txt:
TUM poses T_world_camRect0 at the sequence start and at every window end (10 Hz for 100 ms
windows), the window motions T_t0_t1 (the pose net's, refined by contrast maximisation unless
the run set pose_refinement.iterations=0) chained. The folder counts as finished once done.json
exists. This reader keeps rows with NaN or inf (a diverged network) so that the pipeline can
flag the affected windows instead of rejecting the whole source.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from evmoseg.data.poses import read_tum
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
    t_us, T = read_tum(path, nonfinite_poses="nan", min_rows=2)
    return EventsTrajectory(t_us, T, path)
