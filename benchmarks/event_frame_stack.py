"""Event representations on the same 5 M events (10 bins x 480 x 640): M events/s and ratios.

Ours (the signed frame stack, the per-polarity one, the voxel grid) against np.add.at and, where
the optional `bench` extra is installed (`pip install -e '.[bench]'`), against what users would
otherwise call: tonic's ToFrame / ToVoxelGrid and evlib's create_event_frame /
create_voxel_grid (densified to an array, as a network needs). Target: >= 4x np.add.at.
"""

from __future__ import annotations

import importlib.util
import time

import numpy as np

from evmoseg.events import event_frame_stack, voxel_grid

N, B, H, W, SPAN = 5_000_000, 10, 480, 640, 100_000


def best_of(fn, repeats: int = 5) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def library_runs(ev: dict[str, np.ndarray]) -> dict[str, tuple]:
    """{name: (callable, our equivalent's name)} of the installed libraries, on ev."""
    runs: dict[str, tuple] = {}
    on = (ev["p"] > 0).astype(np.int8)
    if importlib.util.find_spec("tonic"):
        import tonic.transforms as T

        structured = np.zeros(
            N, [("x", np.int16), ("y", np.int16), ("t", np.int64), ("p", np.int8)]
        )
        structured["x"], structured["y"], structured["t"], structured["p"] = (
            ev["x"],
            ev["y"],
            ev["t"],
            on,
        )
        to_frame = T.ToFrame(sensor_size=(W, H, 2), n_time_bins=B)
        to_voxel = T.ToVoxelGrid(sensor_size=(W, H, 2), n_time_bins=B)
        runs["tonic ToFrame"] = (lambda: to_frame(structured), "per-pol")
        runs["tonic ToVoxelGrid"] = (lambda: to_voxel(structured), "voxel")
    else:
        print("  (tonic not installed: pip install -e '.[bench]')")
    if importlib.util.find_spec("evlib"):
        import evlib
        import polars as pl

        frame = pl.DataFrame(
            {
                "t": pl.Series(ev["t"]).cast(pl.Duration("us")),
                "x": ev["x"].astype(np.int16),
                "y": ev["y"].astype(np.int16),
                "polarity": on,
            }
        )

        def evlib_frame() -> np.ndarray:
            df = evlib.create_event_frame(frame, H, W, B)
            out = np.zeros((B, 2, H, W), np.uint32)
            cols = [df[c].to_numpy() for c in ("time_bin", "polarity", "y", "x")]
            out[tuple(cols)] = df["count"].to_numpy()
            return out

        def evlib_voxel() -> np.ndarray:
            return evlib.densify_voxel_grid(evlib.create_voxel_grid(frame, H, W, B), B, H, W)

        runs["evlib create_event_frame"] = (evlib_frame, "per-pol")
        runs["evlib create_voxel_grid"] = (evlib_voxel, "voxel")
    else:
        print("  (evlib not installed: pip install -e '.[bench]')")
    return runs


def main() -> None:
    rng = np.random.default_rng(0)
    t = np.sort(rng.integers(0, SPAN, N)).astype(np.int64)
    ev = {
        "x": rng.integers(0, W, N).astype(np.uint16),
        "y": rng.integers(0, H, N).astype(np.uint16),
        "t": t,
        "p": rng.choice(np.array([-1, 1], np.int8), N),
    }

    def add_at() -> np.ndarray:
        out = np.zeros((B, H, W), np.float32)
        b = np.minimum(ev["t"] * B // SPAN, B - 1)
        np.add.at(out, (b, ev["y"].astype(np.int64), ev["x"].astype(np.int64)), ev["p"])
        return out

    assert np.array_equal(add_at(), event_frame_stack(ev, 0, SPAN, B, H, W))
    ours = {
        "signed": best_of(lambda: event_frame_stack(ev, 0, SPAN, B, H, W)),
        "per-pol": best_of(lambda: event_frame_stack(ev, 0, SPAN, B, H, W, per_polarity=True)),
        "voxel": best_of(lambda: voxel_grid(ev, 0, SPAN, B, H, W, normalize=False), repeats=3),
    }
    t_ref = best_of(add_at, repeats=2)
    print(f"event representations, {N / 1e6:.0f} M events, {B}x{H}x{W}")
    print(f"  evmoseg signed stack      {N / ours['signed'] / 1e6:7.1f} M ev/s")
    print(f"  evmoseg per-polarity      {N / ours['per-pol'] / 1e6:7.1f} M ev/s")
    print(f"  evmoseg voxel grid        {N / ours['voxel'] / 1e6:7.1f} M ev/s")
    print(f"  np.add.at                 {N / t_ref / 1e6:7.1f} M ev/s")
    print(f"  ratio                     {t_ref / ours['signed']:7.2f}x  (target >= 4x)")
    for name, (fn, equivalent) in library_runs(ev).items():
        t_lib = best_of(fn, repeats=3)
        print(
            f"  {name:25s} {N / t_lib / 1e6:7.1f} M ev/s; evmoseg {equivalent}: "
            f"{t_lib / ours[equivalent]:.2f}x its speed"
        )


if __name__ == "__main__":
    main()
