"""DSEC-style voxel grid (for baselines): polarity spread bilinearly over B time bins.

Time is normalised over the FIXED window, `tn = (B - 1) (t - t_start) / (t_end - t_start)`
(the DSEC scripts use the first/last event instead; a fixed window keeps bins comparable across
windows). Each event votes `p * (1 - |tn - b|)` into the two nearest bins b and, for float
(rectified) coordinates, bilinearly into the four nearest pixels. Optionally the non-zero cells
are standardised (mean 0, std 1) as in the DSEC baseline.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from evmoseg.events.array import Events
from evmoseg.events.frame_stack import _check_window, window_offsets


def voxel_grid(
    events: Events,
    t_start_us: int,
    t_end_us: int,
    num_bins: int,
    height: int,
    width: int,
    normalize: bool = True,
) -> np.ndarray:
    """(B, H, W) float32 voxel grid of the window's events."""
    _check_window(t_start_us, t_end_us, num_bins)
    grid = np.zeros(num_bins * height * width, np.float64)
    if events["t"].size:
        t, span = window_offsets(events["t"], t_start_us, t_end_us)
        tn = (num_bins - 1) * t / span
        if np.issubdtype(events["x"].dtype, np.floating):
            grid += _bilinear_votes(events, tn, num_bins, height, width)
        else:
            grid += _integer_votes(events, tn, num_bins, height, width)
    grid = grid.reshape(num_bins, height, width)
    if normalize:
        nonzero = grid != 0
        if nonzero.any():
            mean, std = grid[nonzero].mean(), grid[nonzero].std()
            grid[nonzero] = (grid[nonzero] - mean) / (std if std > 0 else 1.0)
    return grid.astype(np.float32)


def _bilinear_votes(events: Events, tn: np.ndarray, num_bins: int, height: int, width: int):
    """(B H W,) float64 votes of events at float (rectified) coordinates: bilinear in time
    and space; votes outside the image are dropped."""
    grid = np.zeros(num_bins * height * width, np.float64)
    x = events["x"].astype(np.float64)
    y = events["y"].astype(np.float64)
    p = events["p"].astype(np.float64)
    t0, x0, y0 = np.floor(tn), np.floor(x), np.floor(y)
    for dt in (0, 1):
        tb = t0 + dt
        wt = np.maximum(0.0, 1.0 - np.abs(tn - tb))
        for dx in (0, 1):
            xb = x0 + dx
            wx = np.maximum(0.0, 1.0 - np.abs(x - xb))
            for dy in (0, 1):
                yb = y0 + dy
                w = p * wt * wx * np.maximum(0.0, 1.0 - np.abs(y - yb))
                ok = (w != 0) & (tb < num_bins) & (xb >= 0) & (xb < width)
                ok &= (yb >= 0) & (yb < height)
                idx = (tb[ok] * height + yb[ok]) * width + xb[ok]
                grid += np.bincount(idx.astype(np.int64), w[ok], minlength=grid.size)
    return grid


def _integer_votes(events: Events, tn: np.ndarray, num_bins: int, height: int, width: int):
    """(B H W,) float64 votes of events on integer (raw sensor) pixels: each into its own
    pixel of the two bins around tn, in one bincount; pixels outside the image are dropped."""
    x, y = events["x"].astype(np.int64), events["y"].astype(np.int64)
    inside = (x >= 0) & (x < width) & (y >= 0) & (y < height)
    pixel = (y * width + x)[inside]
    tn = tn[inside]
    t0 = np.minimum(tn.astype(np.int64), num_bins - 1)  # tn >= 0: the floor
    frac = tn - t0
    p = events["p"][inside].astype(np.float64)
    upper = t0 + 1 < num_bins
    size = height * width
    idx = np.concatenate([t0 * size + pixel, (t0[upper] + 1) * size + pixel[upper]])
    w = np.concatenate([p * (1.0 - frac), (p * frac)[upper]])
    return np.bincount(idx, w, minlength=num_bins * size)


@dataclass(frozen=True)
class VoxelGrid:
    """Stateless callable twin of `voxel_grid`: events of a window -> (B, H, W)."""

    num_bins: int
    height: int
    width: int
    normalize: bool = True

    @property
    def num_channels(self) -> int:
        return self.num_bins

    def __call__(self, events: Events, t_start_us: int, t_end_us: int) -> np.ndarray:
        return voxel_grid(
            events, t_start_us, t_end_us, self.num_bins, self.height, self.width, self.normalize
        )
