"""Play a finished DSEC-layout recording into a live one, at the pace it was recorded.

What an event camera driver writing a DSEC events.h5 would leave on disk while it records:
the calibration and rectify map first, then the events in chunks of `chunk_ms`, each published
(`EventsH5Writer(live=True)`) once the wall clock has reached its end (divided by `speed`).
`python -m evmoseg.segment --stream` follows such a file; `python -m evmoseg.data replay` is
the command.
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path

from evmoseg.data.dsec.events import EventSlicer
from evmoseg.data.dsec.sequence import EVENTS_FILE, RECTIFY_CANDIDATES
from evmoseg.data.dsec.writer import EventsH5Writer
from evmoseg.errors import DataError


def replay_recording(
    src: Path, dst: Path, speed: float = 1.0, chunk_ms: int = 10
) -> list[tuple[int, float]]:
    """Write sequence folder `src`'s events into `dst` (a new sequence folder: calibration,
    rectify map, live events.h5) as they were recorded; returns (t_us, time.time()) of every
    publication: the absolute microsecond up to which the file was then complete, and when."""
    if speed <= 0 or chunk_ms <= 0:
        raise ValueError(f"speed and chunk_ms must be positive, got {speed}, {chunk_ms}")
    src, dst = Path(src), Path(dst)
    if (dst / EVENTS_FILE).exists():
        raise DataError(dst / EVENTS_FILE, "exists: replay into a new folder")
    source = EventSlicer(src / EVENTS_FILE)
    (dst / EVENTS_FILE).parent.mkdir(parents=True, exist_ok=True)
    shutil.copytree(src / "calibration", dst / "calibration", dirs_exist_ok=True)
    for rel in RECTIFY_CANDIDATES:
        if (src / rel).is_file():
            shutil.copy2(src / rel, dst / rel)
    published: list[tuple[int, float]] = []
    step = chunk_ms * 1000
    wall0 = time.time()
    writer = EventsH5Writer(dst / EVENTS_FILE, source.t_offset_us, live=True)
    try:
        for t0 in range(source.start_us, source.end_us, step):
            t1 = min(t0 + step, source.end_us)
            ev = source.get_events(t0, t1)
            delay = wall0 + (t1 - source.start_us) / 1e6 / speed - time.time()
            if delay > 0:
                time.sleep(delay)
            writer.append(ev["x"], ev["y"], ev["t"], ev["p"], complete_to_us=t1)
            published.append((t1, time.time()))
        writer.close(source.end_us)
    except BaseException:
        writer.abort()
        raise
    return published
