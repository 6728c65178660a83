"""segment_sequence: preparing the next window ahead changes nothing in the results."""

from __future__ import annotations

import cv2
import numpy as np

from evmoseg.data import open_sequence
from evmoseg.segmentation.config import SegmentConfig
from evmoseg.segmentation.results import read_windows
from evmoseg.segmentation.run import segment_sequence


def test_segment_prepares_ahead_to_the_same_results(tiny_data, tiny_checkpoint, tmp_path):
    runs = {}
    for ahead in (True, False):
        cfg = SegmentConfig.model_validate(
            {"prepare_ahead": ahead, "pose_refinement": {"iterations": 3}}
        )
        seq = open_sequence(tiny_data, "ta")
        runs[ahead] = segment_sequence(seq, tiny_checkpoint, tmp_path / str(ahead), cfg, False)
    a, b = (read_windows(runs[k] / "windows.csv") for k in (True, False))
    assert len(a) == 6
    for (t0a, t1a, Ta), (t0b, t1b, Tb) in zip(a, b, strict=True):
        assert (t0a, t1a) == (t0b, t1b)
        np.testing.assert_allclose(Ta, Tb, atol=1e-6)
    for name in ("masks", "probabilities"):
        for pa in sorted((runs[True] / name).glob("*.png")):
            pb = runs[False] / name / pa.name
            assert np.array_equal(cv2.imread(str(pa), -1), cv2.imread(str(pb), -1))
