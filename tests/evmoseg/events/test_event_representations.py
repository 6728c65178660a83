"""Event frame stack, voxel grid and time reversal: known sums and properties."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from evmoseg.events import (
    EventFrameStack,
    Events,
    EventsConfig,
    VoxelGrid,
    build_representation,
    count_factor,
    empty_events,
    event_frame_stack,
    event_frame_stack_torch,
    reverse_events,
    voxel_grid,
)


def make(x, y, t, p) -> Events:
    return Events(
        x=np.asarray(x, np.uint16),
        y=np.asarray(y, np.uint16),
        t=np.asarray(t, np.int64),
        p=np.asarray(p, np.int8),
    )


def random_events(n, h=24, w=32, t0=1_000_000, span=100_000, seed=0) -> Events:
    rng = np.random.default_rng(seed)
    t = np.sort(rng.integers(t0, t0 + span, n))
    return make(rng.integers(0, w, n), rng.integers(0, h, n), t, rng.choice([-1, 1], n))


def test_hand_made_stream_bins():
    # window [1000, 2000) us in 4 bins of 250 us: edges at 1250, 1500, 1750
    ev = make(
        x=[0, 0, 1, 2, 2, 3],
        y=[0, 0, 0, 1, 1, 2],
        t=[1000, 1249, 1250, 1700, 1750, 2000],
        p=[1, 1, -1, 1, -1, 1],
    )
    s = event_frame_stack(ev, 1000, 2000, num_bins=4, height=3, width=4)
    assert s.shape == (4, 3, 4) and s.dtype == np.float32
    assert s[0, 0, 0] == 2  # two ON events in the first bin
    assert s[1, 0, 1] == -1
    assert s[2, 1, 2] == 1
    assert s[3, 1, 2] == -1 and s[3, 2, 3] == 1  # t == t_end lands in the last bin
    assert np.abs(s).sum() == 6
    pp = event_frame_stack(ev, 1000, 2000, 4, 3, 4, per_polarity=True)
    assert pp.shape == (4, 2, 3, 4) and pp[0, 1, 0, 0] == 2 and pp[1, 0, 0, 1] == 1


def test_bins_are_relative_to_window_not_first_event():
    ev = make([1], [1], [1_090_000], [1])
    s = event_frame_stack(ev, 1_000_000, 1_100_000, 10, 4, 4)
    assert s[9, 1, 1] == 1 and s[:9].sum() == 0


def test_sums_equal_event_counts_and_sorted_unsorted_agree():
    ev = random_events(20_000)
    s = event_frame_stack(ev, 1_000_000, 1_100_000, 10, 24, 32)
    assert s.sum() == ev["p"].sum()
    pp = event_frame_stack(ev, 1_000_000, 1_100_000, 10, 24, 32, per_polarity=True)
    assert pp.sum() == 20_000
    assert np.array_equal(pp[:, 1] - pp[:, 0], s)
    perm = np.random.default_rng(1).permutation(20_000)
    shuffled = Events(**{k: v[perm] for k, v in ev.items()})
    assert np.array_equal(event_frame_stack(shuffled, 1_000_000, 1_100_000, 10, 24, 32), s)
    # against np.add.at with the documented bin formula
    ref = np.zeros((10, 24, 32))
    b = np.minimum((ev["t"] - 1_000_000) * 10 // 100_000, 9)
    np.add.at(ref, (b, ev["y"].astype(int), ev["x"].astype(int)), ev["p"])
    assert np.array_equal(ref, s)


def test_float_coordinates_round_to_nearest():
    ev = Events(
        x=np.array([0.49, 0.5, 2.6], np.float32),
        y=np.array([0.0, 0.0, 1.4], np.float32),
        t=np.array([0, 1, 2], np.int64),
        p=np.array([1, 1, 1], np.int8),
    )
    s = event_frame_stack(ev, 0, 10, 1, 2, 4)
    assert s[0, 0, 0] == 1 and s[0, 0, 1] == 1 and s[0, 1, 3] == 1


def test_numpy_and_torch_agree():
    ev = random_events(5000, seed=3)
    for per_pol in (False, True):
        ref = event_frame_stack(ev, 1_000_000, 1_100_000, 10, 24, 32, per_pol)
        got = event_frame_stack_torch(
            *(torch.from_numpy(ev[k].astype(np.int64)) for k in ("x", "y", "t", "p")),
            1_000_000,
            1_100_000,
            10,
            24,
            32,
            per_pol,
        )
        assert np.array_equal(got.numpy(), ref)


def test_empty_window_gives_zeros():
    for rep in (EventFrameStack(10, 8, 8), VoxelGrid(5, 8, 8), EventFrameStack(10, 8, 8, True)):
        out = rep(empty_events(), 0, 100_000)
        assert out.shape == (rep.num_channels, 8, 8) and not out.any()


def test_out_of_window_or_image_rejected():
    ev = make([0], [0], [5], [1])
    with pytest.raises(ValueError, match="outside the window"):
        event_frame_stack(ev, 10, 20, 2, 2, 2)
    with pytest.raises(ValueError, match="outside the 2x2 image"):
        event_frame_stack(make([2], [0], [10], [1]), 10, 20, 2, 2, 2)


def test_reversal_twice_is_identity_and_flips():
    ev = random_events(1000)
    rev = reverse_events(ev, 1_000_000, 1_100_000)
    assert np.all(np.diff(rev["t"]) >= 0)
    assert rev["t"].min() > 1_000_000 and rev["t"].max() <= 1_100_000
    assert np.array_equal(rev["p"], -ev["p"][::-1])
    back = reverse_events(rev, 1_000_000, 1_100_000)
    for k in ev:
        assert np.array_equal(back[k], ev[k]) and back[k].dtype == ev[k].dtype


def test_reversed_stack_mirrors_bins():
    # events away from bin edges: the reversed window's stack is the bin-flipped negative
    ev = make([1, 2, 3], [0, 1, 2], [1005, 1260, 1990], [1, -1, 1])
    s = event_frame_stack(ev, 1000, 2000, 4, 3, 4)
    r = event_frame_stack(reverse_events(ev, 1000, 2000), 1000, 2000, 4, 3, 4)
    assert np.array_equal(r, -s[::-1])


def test_voxel_grid_known_values():
    # 3 bins over [0, 100]: tn = 2 t / 100; t = 25 -> tn = 0.5 splits half/half into bins 0, 1
    ev = make([1, 2], [1, 0], [25, 100], [1, -1])
    g = voxel_grid(ev, 0, 100, 3, 2, 3, normalize=False)
    assert g[0, 1, 1] == pytest.approx(0.5) and g[1, 1, 1] == pytest.approx(0.5)
    assert g[2, 0, 2] == pytest.approx(-1.0)
    assert g.sum() == pytest.approx(0.0)
    # float coordinates spread bilinearly
    evf = Events(
        x=np.array([0.25], np.float32),
        y=np.array([0.0], np.float32),
        t=np.array([0], np.int64),
        p=np.array([1], np.int8),
    )
    gf = voxel_grid(evf, 0, 100, 2, 1, 2, normalize=False)
    assert gf[0, 0].tolist() == pytest.approx([0.75, 0.25])
    gn = voxel_grid(random_events(500), 1_000_000, 1_100_000, 5, 24, 32)
    nz = gn[gn != 0]
    assert abs(nz.mean()) < 1e-5 and nz.std() == pytest.approx(1.0, abs=1e-4)


def test_build_representation_from_config():
    rep = build_representation(EventsConfig(), 48, 64)
    assert isinstance(rep, EventFrameStack) and rep.num_channels == 10
    rep = build_representation(EventsConfig(representation="voxel_grid", num_bins=5), 48, 64)
    assert isinstance(rep, VoxelGrid) and rep.num_channels == 5


def test_count_factor_matches_the_counts_a_model_pixel_gathers():
    assert count_factor(0.5, 0.5, None) == 1.0  # raw counts
    assert count_factor(0.5, 0.5, 0.5) == pytest.approx(1.0)  # the training scale itself
    assert count_factor(1.0, 1.0, 0.5) == pytest.approx(2.0)  # a sensor at the model size
    assert count_factor(0.25, 0.25, 0.5) == pytest.approx(0.5)  # a sensor twice as fine
    assert count_factor(0.5, 0.125, 0.25) == pytest.approx(1.0)  # the geometric mean
    assert count_factor(1.0, 1.0, 0.5, exponent=2.0) == pytest.approx(4.0)  # area law
    assert count_factor(0.25, 0.25, 0.5, exponent=0.0) == 1.0
