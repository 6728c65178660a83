"""Event frame stack (the paper's input): B equal time bins over a FIXED window, one frame per bin.

Bin of an event: `b = floor((t - t_start_us) * B / (t_end_us - t_start_us))`, clipped to B - 1 so
that t == t_end_us (which time reversal produces from t == t_start_us) lands in the last bin. Bins
are relative to the window, never to the first or last event. Each frame holds the signed
polarity sum per pixel, or (per_polarity) separate ON / OFF counts. Float (rectified) coordinates
are rounded to the nearest pixel.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from evmoseg.events.array import Events

if TYPE_CHECKING:
    import torch


def _check_window(t_start_us: int, t_end_us: int, num_bins: int) -> None:
    if t_end_us <= t_start_us:
        raise ValueError(f"empty window [{t_start_us}, {t_end_us}) us")
    if num_bins < 1:
        raise ValueError(f"num_bins must be >= 1, got {num_bins}")


def pixel_coords(
    x: np.ndarray, y: np.ndarray, width: int, height: int
) -> tuple[np.ndarray, np.ndarray]:
    """Integer pixel coordinates (int32), float ones rounded; raises if outside the image."""
    if np.issubdtype(x.dtype, np.floating):
        x = np.floor(x + 0.5)
        y = np.floor(y + 0.5)
    # int32 halves memory traffic; H * W * 2 of any event camera fits easily.
    xi, yi = x.astype(np.int32), y.astype(np.int32)
    if xi.size and (xi.min() < 0 or xi.max() >= width or yi.min() < 0 or yi.max() >= height):
        raise ValueError(f"event coordinates outside the {width}x{height} image")
    return xi, yi


def window_offsets(t_us: np.ndarray, t_start_us: int, t_end_us: int) -> tuple[np.ndarray, int]:
    """((N,) int64 event times after t_start_us, the window's span), both in us; raises if an
    event lies outside [start, end]."""
    dt = np.asarray(t_us, np.int64) - int(t_start_us)
    span = int(t_end_us) - int(t_start_us)
    if dt.size and (dt.min() < 0 or dt.max() > span):
        raise ValueError(f"event times outside the window [{t_start_us}, {t_end_us}] us")
    return dt, span


def time_bins(t_us: np.ndarray, t_start_us: int, t_end_us: int, num_bins: int) -> np.ndarray:
    """(N,) int64 bin index of each event time; raises if an event lies outside [start, end]."""
    dt, span = window_offsets(t_us, t_start_us, t_end_us)
    return np.minimum(dt * num_bins // span, num_bins - 1)


def bin_edges(t_us: np.ndarray, t_start_us: int, t_end_us: int, num_bins: int) -> np.ndarray:
    """(B + 1,) index boundaries of the bins in a SORTED time array (same bins as `time_bins`).

    Bin k holds k * span <= (t - t_start) * B < (k + 1) * span, i.e. its first microsecond is
    t_start + ceil(k * span / B); the last bin also takes t == t_end.
    """
    span = int(t_end_us) - int(t_start_us)
    if t_us.size and (t_us[0] < t_start_us or t_us[-1] > t_end_us):
        raise ValueError(f"event times outside the window [{t_start_us}, {t_end_us}] us")
    k = np.arange(num_bins, dtype=np.int64)
    first_us = int(t_start_us) - (-k * span // num_bins)
    return np.append(np.searchsorted(t_us, first_us, side="left"), t_us.size)


def count_factor(
    sx: float, sy: float, counts_at_scale: float | None, exponent: float = 1.0
) -> float:
    """Factor on the counts of a stack binned at (sx, sy) model pixels per sensor pixel so that
    they match those learned at `counts_at_scale`: (sqrt(sx sy) / counts_at_scale) ** exponent
    (1.0 when counts_at_scale is None: raw counts).

    A model pixel gathers the events of the sensor pixels it covers, so its counts grow with
    the linear scale 1 / sqrt(sx sy): about with its square for an edge on a textureless
    background, less where a coarser sensor averages fine texture away.
    """
    if counts_at_scale is None:
        return 1.0
    return float((np.sqrt(sx * sy) / counts_at_scale) ** exponent)


def event_frame_stack(
    events: Events,
    t_start_us: int,
    t_end_us: int,
    num_bins: int,
    height: int,
    width: int,
    per_polarity: bool = False,
) -> np.ndarray:
    """(B, H, W) float32 signed polarity sums, or (B, 2, H, W) OFF/ON counts if per_polarity.

    Fast path for time-sorted events (every reader returns them sorted): bins are contiguous
    index ranges found by binary search, and each is counted with one unweighted np.bincount
    over `pixel * 2 + is_on` (integer counting beats both np.add.at and a weighted bincount).
    """
    _check_window(t_start_us, t_end_us, num_bins)
    x, y = pixel_coords(events["x"], events["y"], width, height)
    t = np.asarray(events["t"])
    pixel_pol = (y * width + x) * 2 + (events["p"] > 0)  # (N,) index into (H, W, 2)
    counts = np.empty((num_bins, height * width * 2), np.int64)
    if t.size < 2 or np.all(t[1:] >= t[:-1]):
        edges = bin_edges(t, t_start_us, t_end_us, num_bins)
        for k in range(num_bins):
            counts[k] = np.bincount(pixel_pol[edges[k] : edges[k + 1]], minlength=counts.shape[1])
    else:
        b = time_bins(t, t_start_us, t_end_us, num_bins)
        flat = np.bincount(b * counts.shape[1] + pixel_pol, minlength=counts.size)
        counts[:] = flat.reshape(counts.shape)
    counts = counts.reshape(num_bins, height, width, 2)
    if per_polarity:
        return np.ascontiguousarray(counts.transpose(0, 3, 1, 2), dtype=np.float32)
    return (counts[..., 1] - counts[..., 0]).astype(np.float32)


def event_frame_stack_torch(
    x: torch.Tensor,
    y: torch.Tensor,
    t_us: torch.Tensor,
    p: torch.Tensor,
    t_start_us: int,
    t_end_us: int,
    num_bins: int,
    height: int,
    width: int,
    per_polarity: bool = False,
) -> torch.Tensor:
    """Torch twin of `event_frame_stack` (same bins and rounding) on the tensors' device."""
    import torch  # here: reading events must not import torch

    _check_window(t_start_us, t_end_us, num_bins)
    if x.is_floating_point():
        x, y = torch.floor(x + 0.5), torch.floor(y + 0.5)
    x, y = x.long(), y.long()
    if x.numel() and (x.min() < 0 or x.max() >= width or y.min() < 0 or y.max() >= height):
        raise ValueError(f"event coordinates outside the {width}x{height} image")
    dt = t_us.long() - int(t_start_us)
    span = int(t_end_us) - int(t_start_us)
    if dt.numel() and (dt.min() < 0 or dt.max() > span):
        raise ValueError(f"event times outside the window [{t_start_us}, {t_end_us}] us")
    b = torch.clamp(torch.div(dt * num_bins, span, rounding_mode="floor"), max=num_bins - 1)
    on = (p > 0).long()
    idx = ((b * height + y) * width + x) * 2 + on
    counts = torch.bincount(idx, minlength=num_bins * height * width * 2)
    counts = counts.view(num_bins, height, width, 2)
    if per_polarity:
        return counts.permute(0, 3, 1, 2).float().contiguous()
    return (counts[..., 1] - counts[..., 0]).float()


@dataclass(frozen=True)
class EventFrameStack:
    """The paper's representation as a stateless callable: events of a window -> (C, H, W)."""

    num_bins: int
    height: int
    width: int
    per_polarity: bool = False

    @property
    def num_channels(self) -> int:
        return self.num_bins * (2 if self.per_polarity else 1)

    def __call__(self, events: Events, t_start_us: int, t_end_us: int) -> np.ndarray:
        stack = event_frame_stack(
            events, t_start_us, t_end_us, self.num_bins, self.height, self.width, self.per_polarity
        )
        return stack.reshape(self.num_channels, self.height, self.width)
