"""The sequence a benchmark runs on: a named one, else a synthetic city drive it generates."""

from __future__ import annotations

from pathlib import Path


def sequence_or_generated(
    data_root: str, seq: str | None, tmp: Path, duration_s: float, resolution: tuple[int, int]
) -> Path:
    """The folder of sequence `seq` under data_root or, without one, a `city` drive (seed 300)
    of duration_s at resolution (width, height) written under tmp."""
    if seq:
        from evmoseg.data import open_sequence

        return open_sequence(Path(data_root), seq).path
    from evmoseg.sim.config import load_profile
    from evmoseg.sim.generate import generate_sequence

    path = tmp / f"synth_city_{resolution[0]}x{resolution[1]}"
    generate_sequence(path, load_profile("city"), duration_s, resolution, 300, False)
    return path
