"""ESIM-style event camera: known crossing times, refractory, noise rates and invariants."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from evmoseg.events import Events
from evmoseg.sim.event_camera import (
    EventCamera,
    EventCameraConfig,
    intensity_from_log,
    log_intensity,
)


def exact_camera(h: int = 1, w: int = 1, refractory_us: int = 0, seed: int = 0) -> EventCamera:
    """Thresholds exact in float (0.25), no mismatch, no noise."""
    return EventCamera(
        h,
        w,
        EventCameraConfig(
            contrast_on=0.25,
            contrast_off=0.25,
            contrast_sigma=0.0,
            refractory_us=refractory_us,
            leak_rate_hz=0.0,
            shot_rate_hz=0.0,
        ),
        np.random.default_rng(seed),
    )


def frame(*values: float) -> np.ndarray:
    return np.asarray([values], np.float32)


def by_pixel(ev: Events, w: int) -> list[tuple[int, int, int]]:
    """Events as (pixel, t, p) sorted by pixel then time: comparable across render schedules."""
    pix = ev["y"].astype(np.int64) * w + ev["x"]
    order = np.lexsort((ev["t"], pix))
    return list(
        zip(pix[order].tolist(), ev["t"][order].tolist(), ev["p"][order].tolist(), strict=True)
    )


def concat(parts: list[Events]) -> Events:
    return Events(**{k: np.concatenate([e[k] for e in parts]) for k in ("x", "y", "t", "p")})


def test_ramp_crossings_at_interpolated_floor_times():
    cam = exact_camera(1, 2)
    cam.reset(frame(0.0, 0.0), 0, ref=frame(0.0, 0.0))
    ev = cam.advance(frame(0.6, -0.6), 1000)
    # levels 0.25 and 0.5 at 0.25/0.6 and 0.5/0.6 of the ramp: 416.7 -> 416, 833.3 -> 833
    assert ev["t"].tolist() == [416, 416, 833, 833]
    assert ev["x"].tolist() == [0, 1, 0, 1]
    assert ev["p"].tolist() == [1, -1, 1, -1]
    np.testing.assert_array_equal(cam.ref, frame(0.5, -0.5))
    np.testing.assert_array_equal(cam.last_log_intensity, frame(0.6, -0.6))
    assert cam.t_us == 1000


def test_ramp_back_uses_the_same_level_grid():
    cam = exact_camera(1, 2)
    cam.reset(frame(0.0, 0.0), 0, ref=frame(0.0, 0.0))
    cam.advance(frame(0.6, -0.6), 1000)
    back = cam.advance(frame(0.0, 0.0), 2000)
    # pixel 0 falls through 0.25 and 0.0; pixel 1 rises through -0.25 and 0.0, both at
    # 1000 + (0.6 - 0.25) / 0.6 * 1000 = 1583.3 and at the end of the ramp
    assert by_pixel(back, 2) == [(0, 1583, -1), (0, 2000, -1), (1, 1583, 1), (1, 2000, 1)]
    np.testing.assert_array_equal(cam.ref, frame(0.0, 0.0))
    again = cam.advance(frame(0.6, -0.6), 3000)
    assert again["t"].tolist() == [2416, 2416, 2833, 2833]
    assert again["p"].tolist() == [1, -1, 1, -1]
    # a wiggle that stays within one threshold of ref (0.5 / -0.5) emits nothing
    assert cam.advance(frame(0.7, -0.7), 4000)["t"].size == 0
    assert cam.advance(frame(0.3, -0.3), 5000)["t"].size == 0


def test_one_big_step_equals_ten_sub_renders():
    h, w = 20, 30
    rng = np.random.default_rng(3)
    L0 = rng.normal(-1.0, 0.5, (h, w)).astype(np.float32)
    L1 = (L0 + rng.normal(0.0, 1.0, (h, w))).astype(np.float32)

    def camera() -> EventCamera:
        cam = EventCamera(
            h,
            w,
            EventCameraConfig(refractory_us=0, leak_rate_hz=0.0, shot_rate_hz=0.0),
            np.random.default_rng(7),
        )
        cam.reset(L0, 1_000_000)
        return cam

    big = camera()
    one = big.advance(L1, 1_010_000)
    small = camera()
    parts = []
    for i in range(1, 11):
        Li = L1 if i == 10 else (L0 + (L1 - L0) * np.float32(i / 10)).astype(np.float32)
        parts.append(small.advance(Li, 1_000_000 + 1000 * i))
    ten = concat(parts)

    assert one["t"].size > 1000
    a, b = by_pixel(one, w), by_pixel(ten, w)
    assert len(a) == len(b)
    assert [(pix, p) for pix, _, p in a] == [(pix, p) for pix, _, p in b]
    assert max(abs(ta - tb) for (_, ta, _), (_, tb, _) in zip(a, b, strict=True)) <= 1
    np.testing.assert_allclose(big.ref, small.ref, atol=1e-5)


def test_refractory_drops_events_but_moves_ref():
    cam = exact_camera(refractory_us=100)
    cam.reset(frame(0.0), 0, ref=frame(0.0))
    # levels 0.25, 0.5, 0.75, 1.0 at 50, 100, 150, 200 us: 100 is 50 us after 50 (dropped), 150
    # is 100 us after the last emitted event (kept, the bound is inclusive), 200 is dropped
    ev = cam.advance(frame(1.0), 200)
    assert ev["t"].tolist() == [50, 150]
    assert ev["p"].tolist() == [1, 1]
    np.testing.assert_array_equal(cam.ref, frame(1.0))

    free = exact_camera(refractory_us=0)
    free.reset(frame(0.0), 0, ref=frame(0.0))
    assert free.advance(frame(1.0), 200)["t"].tolist() == [50, 100, 150, 200]


def test_refractory_spans_renders():
    cam = exact_camera(refractory_us=100)
    cam.reset(frame(0.0), 0, ref=frame(0.0))
    assert cam.advance(frame(0.25), 50)["t"].tolist() == [50]
    # the next crossing, 50 us later in the next render, is dropped; ref still moves to 0.5
    assert cam.advance(frame(0.5), 100)["t"].size == 0
    np.testing.assert_array_equal(cam.ref, frame(0.5))
    assert cam.advance(frame(0.75), 400)["t"].tolist() == [400]


def noise_camera(h: int, w: int, seed: int = 0, **kwargs) -> EventCamera:
    args = dict(contrast_sigma=0.0, leak_rate_hz=0.0, shot_rate_hz=0.0) | kwargs
    return EventCamera(h, w, EventCameraConfig(**args), np.random.default_rng(seed))


def run_static(cam: EventCamera, L: np.ndarray, steps: int, dt_us: int) -> Events:
    cam.reset(L, 0)
    parts = []
    for i in range(1, steps + 1):
        ev = cam.advance(L, i * dt_us)
        assert np.all((ev["t"] >= (i - 1) * dt_us) & (ev["t"] < i * dt_us))
        parts.append(ev)
    return concat(parts)


def test_leak_events_are_on_at_the_configured_rate():
    h, w, rate, seconds = 100, 100, 0.5, 10.0
    cam = noise_camera(h, w, leak_rate_hz=rate, leak_rate_sigma=0.5)
    ev = run_static(cam, np.full((h, w), -1.0, np.float32), 1000, 10_000)
    expected = h * w * rate * seconds
    # Poisson sd ~224 plus ~0.5% from the sampled log-normal rates: 3% is > 4 sd
    assert abs(ev["t"].size - expected) < 0.03 * expected
    assert np.all(ev["p"] == 1)
    # log-normal per-pixel rates: counts are over-dispersed relative to one shared Poisson rate
    counts = np.bincount(ev["y"].astype(np.int64) * w + ev["x"], minlength=h * w)
    assert counts.var() > 1.1 * counts.mean()


def test_shot_noise_rate_grows_in_the_dark_and_polarity_is_balanced():
    h, w, rate, dark, seconds = 60, 100, 2.0, 3.0, 5.0
    cam = noise_camera(h, w, shot_rate_hz=rate, shot_dark_factor=dark)
    I = np.ones((h, w), np.float32)
    I[20:40] = 0.5
    I[40:] = 0.0
    ev = run_static(cam, cam.log_intensity(I), 500, 10_000)
    band = ev["y"] // 20
    # rate(I) = rate * (dark + (1 - dark) * I): 2, 4 and 6 Hz per pixel
    for b, factor in enumerate([1.0, 2.0, 3.0]):
        expected = 20 * w * rate * factor * seconds
        assert abs(np.count_nonzero(band == b) - expected) < 0.03 * expected
    on_fraction = np.mean(ev["p"] == 1)
    assert abs(on_fraction - 0.5) < 0.01  # sd ~0.0013 over ~80k events


def test_hot_pixels_are_a_fixed_share_firing_at_their_rate():
    h, w, share, rate, seconds = 100, 100, 0.01, 40.0, 2.0
    cam = noise_camera(h, w, hot_pixel_fraction=share, hot_pixel_rate_hz=rate)
    ev = run_static(cam, np.full((h, w), -1.0, np.float32), 200, 10_000)
    counts = np.bincount(ev["y"].astype(np.int64) * w + ev["x"], minlength=h * w)
    hot = np.flatnonzero(counts)
    # the share is binomial around 100 pixels (sd 10); every one of them fires (80 expected each)
    assert 60 <= hot.size <= 140
    assert abs(counts[hot].mean() - rate * seconds) < 0.1 * rate * seconds
    assert abs(np.mean(ev["p"] == 1) - 0.5) < 0.03
    # the same pixels stay hot: each fires in both halves of the run
    pix = ev["y"].astype(np.int64) * w + ev["x"]
    first = ev["t"] < 1_000_000
    assert set(pix[first]) == set(pix[~first]) == set(hot)


def test_no_hot_pixels_leaves_the_random_stream_unchanged():
    L = np.full((20, 30), -1.0, np.float32)
    base = run_static(noise_camera(20, 30, shot_rate_hz=5.0), L, 20, 10_000)
    zero = run_static(noise_camera(20, 30, shot_rate_hz=5.0, hot_pixel_rate_hz=0.0), L, 20, 10_000)
    assert all(np.array_equal(base[k], zero[k]) for k in ("x", "y", "t", "p"))


def test_static_input_without_noise_is_silent():
    cam = exact_camera(4, 5)
    L = np.random.default_rng(0).normal(-1.0, 0.3, (4, 5)).astype(np.float32)
    cam.reset(L, 0)
    for i in range(1, 4):
        ev = cam.advance(L, 1000 * i)
        assert ev["t"].size == 0
        assert ev["x"].dtype == np.uint16 and ev["t"].dtype == np.int64 and ev["p"].dtype == np.int8
    # changes below every threshold stay silent too
    assert cam.advance(L + np.float32(0.001), 5000)["t"].size == 0


def smooth_sequence(h: int, w: int, n: int, seed: int) -> list[np.ndarray]:
    """Log-intensity frames of a smoothly drifting and brightening random pattern."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    waves = [
        (rng.normal(0, 0.3, 2), rng.uniform(0, 2 * np.pi), rng.normal(0, 0.5)) for _ in range(4)
    ]
    frames = []
    for i in range(n):
        s = i / n
        I = 0.4 + 0.25 * s * np.sin(3 * s)
        for (ky, kx), phase, speed in waves:
            I = I + 0.1 * np.sin(ky * yy + kx * xx + phase + speed * 10 * s)
        frames.append(log_intensity(np.clip(I, 0.0, 1.0)))
    return frames


def test_signed_threshold_sum_tracks_log_intensity_change():
    h, w = 30, 40
    frames = smooth_sequence(h, w, 200, seed=1)
    cam = EventCamera(
        h,
        w,
        EventCameraConfig(refractory_us=0, leak_rate_hz=0.0, shot_rate_hz=0.0),
        np.random.default_rng(2),
    )
    cam.reset(frames[0], 0, ref=frames[0])
    ev = concat([cam.advance(L, 500 * i) for i, L in enumerate(frames[1:], start=1)])
    assert ev["t"].size > 3 * h * w

    pix = ev["y"].astype(np.int64) * w + ev["x"]
    C = np.where(ev["p"] > 0, cam.contrast_on.ravel()[pix], cam.contrast_off.ravel()[pix])
    total = np.bincount(pix, weights=ev["p"] * C.astype(np.float64), minlength=h * w)
    change = (frames[-1] - frames[0]).astype(np.float64).ravel()
    bound = np.maximum(cam.contrast_on, cam.contrast_off).ravel()
    assert np.all(np.abs(change - total) < bound + 1e-5)
    # ref moved by exactly the emitted thresholds
    np.testing.assert_allclose(cam.ref.ravel() - frames[0].ravel(), total, atol=1e-4)


def test_output_is_sorted_typed_and_within_the_render_interval():
    h, w = 30, 40
    frames = smooth_sequence(h, w, 40, seed=4)
    cam = EventCamera(
        h, w, EventCameraConfig(shot_rate_hz=50.0, leak_rate_hz=20.0), np.random.default_rng(5)
    )
    cam.reset(frames[0], 1_700_000_000_000)
    t_prev = cam.t_us
    seen_noise = 0
    for i, L in enumerate(frames[1:], start=1):
        t1 = 1_700_000_000_000 + 2000 * i
        ev = cam.advance(L, t1)
        assert ev["x"].dtype == np.uint16 and ev["y"].dtype == np.uint16
        assert ev["t"].dtype == np.int64 and ev["p"].dtype == np.int8
        assert np.all(np.diff(ev["t"]) >= 0)
        assert np.all((ev["t"] >= t_prev) & (ev["t"] <= t1))
        assert np.all(np.isin(ev["p"], [-1, 1]))
        assert np.all(ev["x"] < w) and np.all(ev["y"] < h)
        seen_noise += ev["t"].size
        t_prev = t1
    assert seen_noise > 0


def test_same_seed_same_events():
    h, w = 30, 40
    frames = smooth_sequence(h, w, 30, seed=6)

    def run(seed: int) -> Events:
        cam = EventCamera(
            h,
            w,
            EventCameraConfig(shot_rate_hz=20.0, leak_rate_hz=5.0),
            np.random.default_rng(seed),
        )
        cam.reset(frames[0], 0)
        return concat([cam.advance(L, 1000 * i) for i, L in enumerate(frames[1:], start=1)])

    a, b, c = run(11), run(11), run(12)
    for key in ("x", "y", "t", "p"):
        np.testing.assert_array_equal(a[key], b[key])
    assert a["t"].size != c["t"].size or not np.array_equal(a["x"], c["x"])


def test_config_is_validated():
    config = EventCameraConfig(contrast_on=0.3, contrast_off=0.15, refractory_us=0, shot_rate_hz=3)
    cam = EventCamera(8, 9, config, np.random.default_rng(1))
    assert cam.refractory_us == 0 and cam.shot_rate_hz == 3.0
    with pytest.raises(ValidationError):
        EventCameraConfig(contrast_on=-0.1)
    with pytest.raises(ValidationError):
        EventCameraConfig(threshold=0.2)


def test_thresholds_are_drawn_once_with_mismatch_and_clipped():
    cam = EventCamera(
        200, 200, EventCameraConfig(contrast_on=0.3, contrast_off=0.2), np.random.default_rng(0)
    )
    assert cam.contrast_on.shape == (200, 200) and cam.contrast_on.dtype == np.float32
    assert abs(cam.contrast_on.mean() - 0.3) < 0.001 and abs(cam.contrast_off.mean() - 0.2) < 0.001
    assert abs(cam.contrast_on.std() - 0.03) < 0.001
    assert not np.array_equal(cam.contrast_on - 0.1, cam.contrast_off)  # independent draws
    wide = EventCamera(50, 50, EventCameraConfig(contrast_sigma=0.2), np.random.default_rng(0))
    assert wide.contrast_on.min() == np.float32(0.01) and wide.contrast_off.min() == np.float32(
        0.01
    )


def test_reset_spreads_ref_over_one_threshold_below_L():
    cam = noise_camera(100, 100, contrast_sigma=0.03)
    L = np.full((100, 100), -2.0, np.float32)
    cam.reset(L, 0)
    phase = (L - cam.ref) / cam.contrast_on
    assert phase.min() >= 0.0 and phase.max() < 1.0
    assert abs(phase.mean() - 0.5) < 0.01
    # the first small brightening fires the pixels closest to their next level
    ev = cam.advance(L + np.float32(0.05), 1000)
    assert 0 < ev["t"].size < 100 * 100
    assert np.all(ev["p"] == 1)


def test_bad_calls_raise():
    cam = exact_camera(2, 3)
    with pytest.raises(RuntimeError):
        cam.advance(np.zeros((2, 3), np.float32), 10)
    cam.reset(np.zeros((2, 3), np.float32), 100)
    with pytest.raises(ValueError, match="not after"):
        cam.advance(np.zeros((2, 3), np.float32), 100)
    with pytest.raises(ValueError, match="shape"):
        cam.advance(np.zeros((3, 2), np.float32), 200)
    with pytest.raises(ValueError, match="non-finite"):
        cam.advance(np.full((2, 3), np.nan, np.float32), 200)


def test_log_intensity_is_lin_log_and_continuous_at_the_joint():
    eps, thr = 1e-3, 20 / 255
    I = np.array([0.2, 0.5, 1.0], np.float32)
    np.testing.assert_allclose(log_intensity(I), np.log(I + eps), rtol=1e-6)
    assert log_intensity(I).dtype == np.float32
    # value and slope match at the joint
    h = 1e-4
    below = log_intensity(np.array([thr - h, thr - 2 * h]))
    above = log_intensity(np.array([thr + h, thr + 2 * h]))
    at = math.log(thr + eps)
    assert abs(below[0] - at) < 2e-3 and abs(above[0] - at) < 2e-3
    slope_below = (below[0] - below[1]) / h
    slope_above = (above[1] - above[0]) / h
    assert abs(slope_below - slope_above) / slope_above < 0.02
    assert abs(slope_below - 1 / (thr + eps)) / slope_below < 0.02
    # linear below the joint, monotonic everywhere, and milder than the pure log in the dark
    ramp = np.linspace(0, 1, 10001, dtype=np.float32)
    assert np.all(np.diff(log_intensity(ramp)) > 0)
    dark = log_intensity(np.array([0.0, thr / 2, thr], np.float32))
    assert abs((dark[1] - dark[0]) - (dark[2] - dark[1])) < 1e-5
    assert log_intensity(np.array([0.0]))[0] > math.log(eps)
    np.testing.assert_allclose(log_intensity(np.array([0.0]), linlog_threshold=0), [math.log(eps)])
    np.testing.assert_allclose(intensity_from_log(log_intensity(ramp)), ramp, atol=2e-6)
