"""End to end: the commands users run, from process start to the last output, and their parts.

On a generated `city` sequence at 320x240 and 640x480 (10 s; `--duration` for less), each
command runs in its own process: windows/s (100 ms windows), real-time factor and the child's
peak memory (getrusage). `segment` runs with its defaults, without preparing the next window
ahead (`prepare_ahead=false`) and without the pose refinement (`pose_refinement.iterations=0`);
the applications (`keypoints`, `ground`, `odometry`) run on the stored masks (`--masks
results`) of the first. Then the parts of `segment` are timed alone, one after the other, in
this process on the same windows (event slicing, `prepare`: the stacks and the networks before
the segmentation net, the segmentation net, the refinement, the PNG writes): the command's
time against their sum is its overhead (start, imports, loading, hashing the checkpoint) less
what preparing ahead gains. `--baseline-repo DIR`
also runs `segment` from another checkout (an older commit) in the same run. Targets (2 cores):
segment with refinement >= 10 windows/s (1x real time) at 320x240, >= 5 at 640x480; the
applications on stored masks >= 2x real time.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from evmoseg.paths import REPO_ROOT as REPO


def run_command(args: list[str], env: dict, cwd: Path = REPO) -> tuple[float, float]:
    """(wall seconds, peak memory MB) of `python -m args...` in a child process run in `cwd`
    (which `python -m` imports from first)."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(
        [sys.executable, "-m", *args], cwd=cwd, env=env, stdout=subprocess.DEVNULL
    )
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(args)} failed with exit code {proc.returncode}")
    return wall, usage.ru_maxrss / 1024


def make_sequence(root: Path, name: str, resolution: str, duration_s: float, env: dict) -> None:
    """The benchmark sequence under root/test/name (generated once)."""
    if (root / "test" / name).is_dir():
        return
    print(f"  generating {name} ({duration_s} s at {resolution}) ...", flush=True)
    sim = ["evmoseg.sim", "--out", str(root), "--split", "test", "--seq", name]
    sim += ["--duration", str(duration_s), "--resolution", resolution, "--seed", "300"]
    run_command([*sim, "--profile", "city", "--no-progress"], env)


def parts_of_segment(root: Path, name: str, out: Path) -> dict[str, float]:
    """Seconds of each part of `segment` run alone on the sequence's windows."""
    import torch

    from evmoseg.data import open_sequence
    from evmoseg.data.ground_truth import ground_truth
    from evmoseg.data.windows import sequence_windows
    from evmoseg.paths import DEFAULT_CHECKPOINT
    from evmoseg.pipeline import MotionSegmenter
    from evmoseg.segmentation.config import SegmentConfig
    from evmoseg.segmentation.run import write_masks

    torch.set_grad_enabled(False)
    cfg = SegmentConfig()
    seq = open_sequence(root, name)
    windows = sequence_windows(seq, cfg.slicer)
    K = ground_truth(seq).K
    seg = MotionSegmenter.from_checkpoint(
        DEFAULT_CHECKPOINT, K, seq.resolution, pose_refinement=cfg.pose_refinement
    )
    times: dict[str, float] = {}
    t0 = time.perf_counter()
    events = [seq.events(a, b) for a, b in windows]
    times["slicing"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    prepared = [seg.prepare(ev, a, b) for ev, (a, b) in zip(events, windows, strict=True)]
    times["prepare"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    results = [seg.finish(p, refine_motion=False) for p in prepared]
    times["segmentation net"] = time.perf_counter() - t0
    seg.reset()
    t0 = time.perf_counter()
    for p in prepared:
        seg.finish(p)
    times["refinement"] = time.perf_counter() - t0 - times["segmentation net"]
    folder = out / "parts"
    for sub in ("masks", "probabilities"):
        (folder / sub).mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    for k, r in enumerate(results):
        write_masks(folder, k, r)
    times["png"] = time.perf_counter() - t0
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=10.0, help="seconds of data")
    parser.add_argument("--data-root", help="where the sequences are (generated if absent)")
    parser.add_argument("--resolutions", default="320x240,640x480")
    parser.add_argument(
        "--baseline-repo", help="also run segment from this checkout (e.g. an older commit)"
    )
    args = parser.parse_args()
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # as the commands (evmoseg.cli)
    tmp = Path(tempfile.mkdtemp(prefix="evmoseg_e2e_"))
    root = Path(args.data_root) if args.data_root else tmp / "data"
    print(f"CPU cores: {os.cpu_count()}, load average {os.getloadavg()[0]:.1f}")
    try:
        for resolution in args.resolutions.split(","):
            name = f"bench_{resolution.replace('x', '_')}_{args.duration:g}s"
            make_sequence(root, name, resolution, args.duration, env)
            windows = int(round(args.duration * 10))
            out = tmp / name
            data = ["--data-root", str(root), "--seq", name, "--no-progress"]
            runs = {}
            segment = ["evmoseg.segment", *data, "--out", str(out / "refined")]
            runs["segment"] = run_command(segment, env)
            serial = ["evmoseg.segment", *data, "--out", str(out / "serial")]
            runs["segment, prepare_ahead off"] = run_command(
                [*serial, "--set", "prepare_ahead=false"], env
            )
            plain = ["evmoseg.segment", *data, "--out", str(out / "plain")]
            runs["segment, no refinement"] = run_command(
                [*plain, "--set", "pose_refinement.iterations=0"], env
            )
            if args.baseline_repo:
                old_repo = Path(args.baseline_repo).resolve()
                old_env = {**env, "PYTHONPATH": str(old_repo)}
                base = ["evmoseg.segment", *data, "--out", str(out / "baseline")]
                runs["segment, baseline repo"] = run_command(base, old_env, old_repo)
            stored = ["--masks", "results", "--results", str(out / "refined")]
            for app in ("keypoints", "ground", "odometry"):
                app_out = ["--out", str(out / app)]
                runs[app] = run_command([f"applications.{app}", *data, *stored, *app_out], env)
            print(f"{resolution}, {args.duration:g} s ({windows} windows):", flush=True)
            for what, (wall, mb) in runs.items():
                print(
                    f"  {what:24s} {wall:7.1f} s  {windows / wall:6.2f} windows/s  "
                    f"{args.duration / wall:5.2f}x real time  peak {mb:6.0f} MB",
                    flush=True,
                )
            # in a fresh process: a child forked from a large parent inherits its peak memory
            with multiprocessing.get_context("spawn").Pool(1) as pool:
                parts = pool.apply(parts_of_segment, (root, name, out))
            total = sum(parts.values())
            print(
                "  segment's parts alone: "
                + ", ".join(f"{k} {v:.1f} s" for k, v in parts.items())
                + f"; sum {total:.1f} s = {windows / total:.2f} windows/s; the command took "
                f"{runs['segment'][0] / total:.2f}x the sum; refinement off "
                f"{runs['segment, no refinement'][0] / runs['segment'][0]:.2f}x its time",
                flush=True,
            )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
