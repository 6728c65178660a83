"""TUM trajectory files (`t_s x y z qx qy qz qw`) as timestamps and 4x4 poses; the rows of any
trajectory text file (`read_rows`, also for KITTI pose files)."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Literal

import numpy as np

from evmoseg.errors import DataError
from evmoseg.io import atomic_open

log = logging.getLogger(__name__)


def read_rows(path: Path, what: str) -> np.ndarray:
    """The numbers of a trajectory text file as (N, columns) rows; '#' lines are comments;
    DataError when the file is absent or is not `what` (e.g. "a TUM trajectory")."""
    if not path.is_file():
        raise DataError(path, "trajectory file not found")
    try:
        return np.loadtxt(path, comments="#", ndmin=2)
    except ValueError as e:
        raise DataError(path, f"not {what} ({e})") from e


def read_tum(
    path: str | Path,
    repeated_times: Literal["error", "drop"] = "error",
    nonfinite_poses: Literal["error", "nan"] = "error",
    min_rows: int = 1,
) -> tuple[np.ndarray, np.ndarray]:
    """(t_us (N,) int64, T_world_sensor (N, 4, 4)) from a TUM file; '#' lines are comments.

    repeated_times "drop": rows repeating the previous time are dropped with a warning (real GT
    files have them, e.g. TUM fr2/desk); decreasing times are always an error.
    nonfinite_poses "nan": a row with NaN/inf (or a zero quaternion) becomes an all-NaN pose, so
    a diverging estimate can be flagged downstream; times must be finite either way.
    """
    path = Path(path)
    data = read_rows(path, "a TUM trajectory")
    if data.size == 0:
        raise DataError(path, "trajectory is empty")
    if data.shape[1] != 8:
        raise DataError(path, f"TUM rows need 8 columns (t x y z qx qy qz qw), got {data.shape[1]}")
    if len(data) < min_rows:
        raise DataError(path, f"need at least {min_rows} poses, got {len(data)}")
    if not np.isfinite(data[:, 0]).all():
        raise DataError(path, "timestamps contain NaN or inf")
    finite = np.isfinite(data[:, 1:]).all(axis=1)
    finite &= np.linalg.norm(np.where(np.isfinite(data[:, 4:]), data[:, 4:], 0), axis=1) > 0
    if nonfinite_poses == "error" and not finite.all():
        raise DataError(path, "trajectory contains NaN or inf")
    t_us = np.round(data[:, 0] * 1e6).astype(np.int64)
    dt = np.diff(t_us)
    if (dt < 0).any() or (repeated_times == "error" and (dt == 0).any()):
        raise DataError(path, "timestamps are not strictly increasing")
    keep = np.concatenate(([True], dt > 0))
    if not keep.all():
        log.warning("%s: dropped %d rows repeating a timestamp", path, int((~keep).sum()))
        data, t_us, finite = data[keep], t_us[keep], finite[keep]
    T = np.full((len(data), 4, 4), np.nan)
    T[finite] = np.eye(4)
    from scipy.spatial.transform import Rotation  # here: commands that read no poses skip scipy

    T[finite, :3, :3] = Rotation.from_quat(data[finite, 4:8]).as_matrix()
    T[finite, :3, 3] = data[finite, 1:4]
    if not finite.all():
        log.warning("%s: %d of %d poses are not finite", path, (~finite).sum(), len(finite))
    return t_us, T


def write_tum(path: str | Path, t_us: np.ndarray, T: np.ndarray) -> None:
    """Write poses (N, 4, 4) at t_us (N,) as a TUM file (seconds, xyzw quaternions), atomically."""
    from scipy.spatial.transform import Rotation

    q = Rotation.from_matrix(T[:, :3, :3]).as_quat()
    with atomic_open(path) as f:
        for t, p, qi in zip(np.asarray(t_us, np.int64), T[:, :3, 3], q, strict=True):
            f.write(f"{t / 1e6:.6f} " + " ".join(f"{v:.9f}" for v in (*p, *qi)) + "\n")
