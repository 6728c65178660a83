"""`segment --stream` latency: from the moment a window's last event is on disk to its mask.

A recording is replayed into a live events.h5 (`evmoseg.data.dsec.replay`, chunks of 10 ms at
`--speed` x real time) while `python -m evmoseg.segment --stream` follows it in its own process,
started `--warmup` seconds earlier (its imports; it then waits for the recording, as on a
robot). Per window: the latency from the replay publishing the window's end to its mask PNG's
modification time; printed for the first window (which includes loading the checkpoint) and,
over the others, as median, 90th percentile and the last window's, with the windows/s the
command sustained. A pipeline slower than the replay falls behind: its latency grows window by
window. Each speed runs with the
default pose refinement and without it. Data: `--data-root R --seq S` (DSEC layout), else a 3 s
synthetic city drive at 320x240 written to a temporary folder (about 40 s on 2 cores).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from bench_sequence import sequence_or_generated

from evmoseg.data.dsec.replay import replay_recording
from evmoseg.segmentation.results import read_windows


def run(src: Path, tmp: Path, speed: float, warmup_s: float, extra: list[str]) -> dict[str, float]:
    live, out = Path(tempfile.mkdtemp(dir=tmp)), Path(tempfile.mkdtemp(dir=tmp))
    command = [sys.executable, "-m", "evmoseg.segment", "--stream", "--data-root", str(live)]
    command += ["--seq", src.name, "--out", str(out), "--no-progress"]
    command += ["--set", "stream.idle_s=3", *(a for s in extra for a in ("--set", s))]
    child = subprocess.Popen(command, stdout=subprocess.DEVNULL, env=os.environ.copy())
    time.sleep(warmup_s)
    published = replay_recording(src, live / src.name, speed)
    if child.wait() != 0:
        raise RuntimeError(f"{' '.join(command)} failed")
    seg = out / src.name / "segmentation"
    ends = np.array([t1 for _, t1, _ in read_windows(seg / "windows.csv")])
    t_pub = np.array([t for t, _ in published])
    wall_pub = np.array([w for _, w in published])
    ready = wall_pub[np.searchsorted(t_pub, ends)]  # the first publication covering the end
    done = np.array([(seg / "masks" / f"{k:06d}.png").stat().st_mtime for k in range(len(ends))])
    latency = done - ready
    return {
        "windows": len(ends),
        "first": float(latency[0]),
        "median": float(np.median(latency[1:])),
        "p90": float(np.percentile(latency[1:], 90)),
        "last": float(latency[-1]),
        "rate": (len(ends) - 2) / max(done[-1] - done[1], 1e-9),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data-root", default="data")
    parser.add_argument("--seq", help="a DSEC-layout sequence (default: generated)")
    parser.add_argument("--speed", type=float, action="append", help="x real time (repeatable)")
    parser.add_argument("--warmup", type=float, default=10.0, help="seconds (default 10)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        src = sequence_or_generated(args.data_root, args.seq, Path(tmp), 3.0, (320, 240))
        print(f"{src.name}: segment --stream on a replay, latency window end -> mask on disk")
        for speed in args.speed or [1.0, 0.25]:
            for label, extra in (
                ("refinement on", []),
                ("refinement off", ["pose_refinement.iterations=0"]),
            ):
                r = run(src, Path(tmp), speed, args.warmup, extra)
                print(
                    f"  {speed:4.2f}x real time, {label:14s}: {r['windows']} windows, latency "
                    f"first {r['first']:.2f} s, then median {r['median']:.2f} s, p90 "
                    f"{r['p90']:.2f} s, last {r['last']:.2f} s; {r['rate']:.2f} windows/s"
                )


if __name__ == "__main__":
    main()
