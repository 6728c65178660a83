"""An ESIM-style event camera: per-pixel log-intensity level crossings between renders, plus noise.

The model (ESIM, v2e and CARLA's DVS sensor share its core) keeps per pixel the log intensity of
the previous render `L0` (at `t0`), the reference level `ref` (the last level crossed) and the time
of the pixel's last event. For a new render `(L1, t1)` the log intensity is interpolated linearly
in time between the two renders; every level `ref + k * pol * C` (k = 1..n) the segment crosses
emits one event at its interpolated time, then `ref` moves to the last level crossed. ON and OFF
thresholds `C_on`, `C_off` are drawn once per pixel (fixed-pattern mismatch). Because `ref` only
ever moves by whole thresholds, a pixel's levels stay on its own grid: no hysteresis beyond the
ON/OFF threshold asymmetry, and `sum(p * C)` over a pixel's events equals the move of its `ref`,
so it tracks the log-intensity change to within one threshold when `ref` starts at `L` (to within
`C_on + C_off` from a random start).

Refractory period (ESIM semantics): a crossing closer than `refractory_us` to the pixel's previous
emitted event is dropped, but `ref` still moves.

Event times are `t0 + floor(frac * (t1 - t0))` in integer microseconds, `frac` in [0, 1] the
interpolated crossing position: flooring keeps every event inside [t0, t1] and never moves an event
past the render that caused it; the cost is a bias of -0.5 us on average.

Noise (v2e-style, both Poisson over [t0, t1) with uniform random times):
  * leak events: ON only, per-pixel rates log-normal around `leak_rate_hz` (mean preserved);
  * shot noise: random polarity, `shot_rate_hz` at full intensity rising linearly to
    `shot_rate_hz * shot_dark_factor` at zero intensity (dark pixels are noisier);
  * hot pixels: a share `hot_pixel_fraction` of the pixels, drawn once, fire random-polarity
    events at `hot_pixel_rate_hz` each whatever the scene does (none by default).
Noise events are independent of the pixel state: they neither move `ref` nor pass through (or
reset) the refractory filter. v2e applies the refractory period to all events; at 0.1-5 Hz per pixel
against a 100 us refractory period, the fraction of noise events that would interact with a signal
event is ~1e-3, not worth a per-pixel time-ordered merge on every render.

Log intensity (`log_intensity`): `L = log(I + eps)` with v2e's lin-log option for dark pixels: below
`linlog_threshold` (20/255) the curve is the tangent line of the log at the joint (continuous in
value and slope), which bounds the gain of dark-pixel noise instead of letting it grow as 1/I.

Cost: only pixels that cross a level (`L1 - ref >= C_on` or `ref - L1 >= C_off`) are touched after
one full-frame pass (one `np.flatnonzero`); the loop over k runs over the shrinking set of pixels
with at least k crossings.
"""

from __future__ import annotations

import logging
import math

import numpy as np
from pydantic import Field

from evmoseg.config import Config
from evmoseg.events.array import Events, empty_events

log = logging.getLogger(__name__)

MIN_CONTRAST = 0.01  # thresholds are clipped from below: a zero threshold would fire forever
DEFAULT_LINLOG_THRESHOLD = 20.0 / 255.0
DEFAULT_EPS = 1e-3

# "No event yet" for the refractory clock: far enough in the past that any time passes the test,
# far enough from int64's limits that `t - _NEVER` cannot overflow.
_NEVER = np.int64(-(2**62))


def log_intensity(
    I: np.ndarray,
    eps: float = DEFAULT_EPS,
    linlog_threshold: float = DEFAULT_LINLOG_THRESHOLD,
) -> np.ndarray:
    """Log intensity `(H, W) float32` of linear intensity `I` (any shape, nominally in [0, 1]).

    `L = log(I + eps)` for `I >= linlog_threshold`; below it, the tangent of that curve at the joint
    (linear in I, continuous in value and slope). `linlog_threshold = 0` gives the pure log.
    Negative intensities are clipped to 0.
    """
    I = np.maximum(np.asarray(I, np.float32), np.float32(0.0))
    L = np.log(I + np.float32(eps))
    if linlog_threshold > 0:
        joint = np.float32(linlog_threshold + eps)
        dark = np.less(I, np.float32(linlog_threshold))
        L_joint = np.float32(math.log(linlog_threshold + eps))
        L[dark] = L_joint + (I[dark] - np.float32(linlog_threshold)) / joint
    return L


def intensity_from_log(
    L: np.ndarray,
    eps: float = DEFAULT_EPS,
    linlog_threshold: float = DEFAULT_LINLOG_THRESHOLD,
) -> np.ndarray:
    """Inverse of `log_intensity`: linear intensity (float32, shape of `L`) from log intensity."""
    L = np.asarray(L, np.float32)
    I = np.exp(L) - np.float32(eps)
    if linlog_threshold > 0:
        L_joint = np.float32(math.log(linlog_threshold + eps))
        dark = np.less(L, L_joint)
        I[dark] = np.float32(linlog_threshold) + (L[dark] - L_joint) * np.float32(
            linlog_threshold + eps
        )
    return I


class EventCameraConfig(Config):
    """Event camera parameters: thresholds in log-intensity units, times in us, rates Hz/pixel."""

    contrast_on: float = Field(0.2, gt=0)
    contrast_off: float = Field(0.2, gt=0)
    contrast_sigma: float = Field(0.03, ge=0)
    refractory_us: int = Field(100, ge=0)
    leak_rate_hz: float = Field(0.1, ge=0)
    leak_rate_sigma: float = Field(0.1, ge=0)
    shot_rate_hz: float = Field(1.0, ge=0)
    shot_dark_factor: float = Field(4.0, ge=0)
    hot_pixel_fraction: float = Field(0.0, ge=0, le=1)
    hot_pixel_rate_hz: float = Field(50.0, ge=0)
    eps: float = Field(DEFAULT_EPS, gt=0)
    linlog_threshold: float = Field(DEFAULT_LINLOG_THRESHOLD, ge=0, lt=1)


class _EventParts:
    """The events of one render in pieces (flat pixel index, time us, polarity), in the order
    they were made; `advance` concatenates and time-sorts them."""

    def __init__(self) -> None:
        self.idx: list[np.ndarray] = []
        self.t: list[np.ndarray] = []
        self.p: list[np.ndarray] = []

    def add(self, idx: np.ndarray, t_us: np.ndarray, p: np.ndarray) -> None:
        self.idx.append(idx)
        self.t.append(t_us)
        self.p.append(p)


class EventCamera:
    """Per-pixel level-crossing event camera of `height x width` pixels with the parameters of
    `cfg` (an EventCameraConfig, which validates them; see the module docstring).

    Thresholds `C_on, C_off ~ N(contrast_on / contrast_off, contrast_sigma)`, clipped at
    `MIN_CONTRAST`, and the per-pixel leak rates are drawn from `rng` once, here; `reset` and
    `advance` draw from the same generator, so a fixed seed and fixed inputs give identical events.
    Call `reset(L, t_us)` once, then `advance(L, t_us)` per render with increasing times.
    """

    def __init__(self, height: int, width: int, cfg: EventCameraConfig, rng: np.random.Generator):
        if height <= 0 or width <= 0 or width > 65536 or height > 65536:
            raise ValueError(f"sensor size {height}x{width}: each side must be in 1..65536")
        self.height = int(height)
        self.width = int(width)
        self.rng = rng
        self.refractory_us = int(cfg.refractory_us)
        self.leak_rate_hz = float(cfg.leak_rate_hz)
        self.shot_rate_hz = float(cfg.shot_rate_hz)
        self.shot_dark_factor = float(cfg.shot_dark_factor)
        self.hot_pixel_rate_hz = float(cfg.hot_pixel_rate_hz)
        self.eps = float(cfg.eps)
        self.linlog_threshold = float(cfg.linlog_threshold)

        n = self.height * self.width
        # State is kept flat (H*W,) so candidate pixels are plain integer indices.
        self._C_on = self._draw_contrast(cfg.contrast_on, cfg.contrast_sigma, n)
        self._C_off = self._draw_contrast(cfg.contrast_off, cfg.contrast_sigma, n)
        self._neg_C_off = -self._C_off

        # Leak rates: log-normal with the median shifted so that the mean stays leak_rate_hz; the
        # cumulative sum lets each render pick leaking pixels in O(events log n).
        if cfg.leak_rate_hz > 0:
            z = rng.standard_normal(n)
            sigma = cfg.leak_rate_sigma
            rates = cfg.leak_rate_hz * np.exp(sigma * z - 0.5 * sigma**2)
            self._leak_cdf = np.cumsum(rates)
        else:
            self._leak_cdf = np.zeros(0)
        # Drawn only when asked for, so the default camera's random stream stays as it was.
        if cfg.hot_pixel_fraction > 0 and cfg.hot_pixel_rate_hz > 0:
            self._hot = np.sort(rng.choice(n, rng.binomial(n, cfg.hot_pixel_fraction), False))
        else:
            self._hot = np.zeros(0, np.intp)

        self._L0 = np.zeros(n, np.float32)
        self._ref = np.zeros(n, np.float32)
        self._t_last = np.full(n, _NEVER, np.int64)
        self._t0: int | None = None
        self._diff = np.empty(n, np.float32)
        self._mask = np.empty(n, np.bool_)
        self._mask2 = np.empty(n, np.bool_)
        log.debug(
            "event camera %dx%d: C_on %.3f+-%.3f, C_off %.3f+-%.3f, refractory %d us",
            self.height,
            self.width,
            self._C_on.mean(),
            self._C_on.std(),
            self._C_off.mean(),
            self._C_off.std(),
            self.refractory_us,
        )

    def _draw_contrast(self, mean: float, sigma: float, n: int) -> np.ndarray:
        C = mean + sigma * self.rng.standard_normal(n) if sigma > 0 else np.full(n, mean)
        return np.maximum(C, MIN_CONTRAST).astype(np.float32)

    # Read-only views of the state, (H, W), for inspection and tests.
    @property
    def contrast_on(self) -> np.ndarray:
        """Per-pixel ON thresholds, `(H, W) float32` log-intensity units."""
        return self._C_on.reshape(self.height, self.width)

    @property
    def contrast_off(self) -> np.ndarray:
        """Per-pixel OFF thresholds, `(H, W) float32` log-intensity units."""
        return self._C_off.reshape(self.height, self.width)

    @property
    def ref(self) -> np.ndarray:
        """Reference levels (last level crossed), `(H, W) float32` (a copy)."""
        return self._ref.reshape(self.height, self.width).copy()

    @property
    def last_log_intensity(self) -> np.ndarray:
        """Log intensity of the previous render `L0`, `(H, W) float32` (a copy)."""
        return self._L0.reshape(self.height, self.width).copy()

    @property
    def t_us(self) -> int | None:
        """Time of the previous render in microseconds (None before `reset`)."""
        return self._t0

    def log_intensity(self, I: np.ndarray) -> np.ndarray:
        """`log_intensity(I)` with this camera's `eps` and `linlog_threshold`: `(H, W) float32`."""
        return log_intensity(I, self.eps, self.linlog_threshold)

    def _flat_frame(self, L: np.ndarray) -> np.ndarray:
        L = np.asarray(L, np.float32)
        if L.shape != (self.height, self.width):
            raise ValueError(
                f"log-intensity frame of shape {L.shape}, expected {(self.height, self.width)}"
            )
        if not np.isfinite(L).all():
            raise ValueError("log-intensity frame has non-finite values")
        return L.reshape(-1)

    def reset(self, L: np.ndarray, t_us: int, ref: np.ndarray | None = None) -> None:
        """Start from log intensity `L` `(H, W) float32` at `t_us`, forgetting all history.

        `ref` defaults to `L - U(0, C_on)` per pixel, so pixels are spread over the phase of their
        threshold and the first window is not starved; pass `ref` `(H, W)` to set it exactly (a
        `ref` a whole threshold or more away from `L` fires at the start of the next render).
        Warming up (advancing over some tens of ms and discarding those events) is still advised.
        """
        flat = self._flat_frame(L)
        self._L0[:] = flat
        if ref is None:
            u = self.rng.random(flat.shape[0], dtype=np.float32)
            self._ref[:] = flat - u * self._C_on
            # Rounding can put L - ref at exactly C_on, which would fire on a static input.
            self._ref[:] = np.where(flat - self._ref >= self._C_on, flat, self._ref)
        else:
            self._ref[:] = self._flat_frame(ref)
        self._t_last.fill(_NEVER)
        self._t0 = int(t_us)

    def advance(self, L1: np.ndarray, t1_us: int) -> Events:
        """Events between the previous render and the render `L1` `(H, W) float32` at `t1_us`.

        Returns `Events` (x, y uint16; t int64 absolute us in [t0, t1]; p int8 +-1), sorted by t
        (stable: ties keep crossing order, then pixel order, then leak, then shot noise).
        """
        if self._t0 is None:
            raise RuntimeError("EventCamera.advance called before reset")
        t0 = self._t0
        t1 = int(t1_us)
        if t1 <= t0:
            raise ValueError(f"render time {t1} us is not after the previous render at {t0} us")
        L1f = self._flat_frame(L1)
        dt = t1 - t0

        parts = _EventParts()
        self._signal_events(L1f, t0, dt, parts)
        self._noise_events(L1f, t0, dt, parts)

        self._L0[:] = L1f
        self._t0 = t1
        if not parts.idx:
            return empty_events()
        idx, t, p = (np.concatenate(a) for a in (parts.idx, parts.t, parts.p))
        if t.size > 1:
            # Offsets from t0 of a short interval sort as uint16, where numpy's stable sort is a
            # radix sort (~15x faster than on int64).
            key = (t - t0).astype(np.uint16) if dt < 65536 else t
            order = np.argsort(key, kind="stable")
            idx, t, p = idx[order], t[order], p[order]
        y, x = np.divmod(idx, self.width)
        return Events(x=x.astype(np.uint16), y=y.astype(np.uint16), t=t, p=p)

    def _signal_events(self, L1f: np.ndarray, t0: int, dt: int, parts: _EventParts) -> None:
        """The threshold crossings from the previous render to L1f over [t0, t0 + dt] us."""
        # One full-frame pass finds the pixels that cross at least one level: comparing with each
        # pixel's own threshold (not the frame's smallest) keeps the candidate set to the firing
        # pixels, which is what the per-pixel work below scales with.
        d = np.subtract(L1f, self._ref, out=self._diff)
        np.greater_equal(d, self._C_on, out=self._mask)
        np.logical_or(
            self._mask, np.less_equal(d, self._neg_C_off, out=self._mask2), out=self._mask
        )
        pix = np.flatnonzero(self._mask)
        if pix.size == 0:
            return
        ref = self._ref[pix]
        L0 = self._L0[pix]
        L1 = L1f[pix]
        delta = L1 - ref
        up = delta > 0
        C = np.where(up, self._C_on[pix], self._C_off[pix])
        # >= 1 for every candidate: |delta| >= C and IEEE division rounds monotonically.
        n = np.floor(np.abs(delta) / C).astype(np.int32)
        step = np.where(up, C, -C)
        pol = np.where(up, np.int8(1), np.int8(-1))
        self._ref[pix] = ref + n.astype(np.float32) * step

        # Crossing k sits at (ref - L0 + k * step) / (L1 - L0) of the way from t0 to t1. The
        # segment's direction always matches the crossing (-C_off < L0 - ref < C_on holds after
        # every render), so the denominator is non-zero except after rounding at a level, where the
        # crossing belongs to the render's start.
        offset = ref - L0
        den = L1 - L0
        nonzero = den != 0
        k = 1
        while True:
            frac = np.zeros_like(den)
            np.divide(offset + np.float32(k) * step, den, out=frac, where=nonzero)
            np.clip(frac, 0.0, 1.0, out=frac)
            t = t0 + np.floor(frac.astype(np.float64) * dt).astype(np.int64)
            if self.refractory_us > 0:
                keep = t - self._t_last[pix] >= self.refractory_us
                if keep.all():
                    self._t_last[pix] = t
                    parts.add(pix, t, pol)
                else:
                    kept = pix[keep]
                    self._t_last[kept] = t[keep]
                    parts.add(kept, t[keep], pol[keep])
            else:
                parts.add(pix, t, pol)
            more = n > k
            if not more.any():
                break
            pix, offset, den, nonzero, step, pol, n = (
                a[more] for a in (pix, offset, den, nonzero, step, pol, n)
            )
            k += 1

    def _noise_events(self, L1f: np.ndarray, t0: int, dt: int, parts: _EventParts) -> None:
        """Leak, shot-noise and hot-pixel events over [t0, t0 + dt) us."""
        dt_s = dt * 1e-6
        if self._leak_cdf.size:
            total = self._leak_cdf[-1]
            count = int(self.rng.poisson(total * dt_s))
            if count:
                u = self.rng.random(count) * total
                idx = np.minimum(np.searchsorted(self._leak_cdf, u, side="right"), L1f.size - 1)
                t = t0 + np.floor(self.rng.random(count) * dt).astype(np.int64)
                parts.add(idx.astype(np.intp), t, np.ones(count, np.int8))
        if self.shot_rate_hz > 0:
            # Thinning: candidates at the darkest rate over all pixels, kept with probability
            # rate(I) / max rate, so the intensity is only evaluated where a candidate falls.
            max_factor = max(1.0, self.shot_dark_factor)
            max_rate = self.shot_rate_hz * max_factor
            count = int(self.rng.poisson(max_rate * L1f.size * dt_s))
            if count:
                idx = self.rng.integers(0, L1f.size, count)
                frac = self.rng.random(count)
                t_off = np.floor(frac * dt)
                # Intensity at the event time, from the linearly interpolated log intensity.
                L = self._L0[idx] + frac.astype(np.float32) * (L1f[idx] - self._L0[idx])
                I = np.clip(intensity_from_log(L, self.eps, self.linlog_threshold), 0.0, 1.0)
                factor = self.shot_dark_factor + (1.0 - self.shot_dark_factor) * I
                keep = self.rng.random(count) * max_factor < factor
                pol = np.where(self.rng.random(count) < 0.5, np.int8(1), np.int8(-1))
                parts.add(idx[keep].astype(np.intp), t0 + t_off[keep].astype(np.int64), pol[keep])
        if self._hot.size:
            count = int(self.rng.poisson(self.hot_pixel_rate_hz * self._hot.size * dt_s))
            if count:
                idx = self._hot[self.rng.integers(0, self._hot.size, count)]
                t = t0 + np.floor(self.rng.random(count) * dt).astype(np.int64)
                pol = np.where(self.rng.random(count) < 0.5, np.int8(1), np.int8(-1))
                parts.add(idx.astype(np.intp), t, pol)
