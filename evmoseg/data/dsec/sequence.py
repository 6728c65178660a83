"""One DSEC-layout sequence (real DSEC or the synthetic world): events, calibration, frames, GT.

Events are served in the rectified left event view (camRect0) by default: raw coordinates are
mapped through `rectify_map.h5` and events landing outside the image are dropped.
"""

from __future__ import annotations

import re
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from evmoseg.data.config import DataConfig
from evmoseg.data.dsec.calibration import Calibration, load_calibration
from evmoseg.data.dsec.events import EventSlicer
from evmoseg.data.dsec.ground_truth import DisparityGT, FlowGT
from evmoseg.data.dsec.images import ImageSequence
from evmoseg.data.dsec.rectify import RectifyMap
from evmoseg.data.masks import MaskSequence
from evmoseg.data.poses import read_tum
from evmoseg.errors import DataError
from evmoseg.events.array import Events

EVENTS_FILE = "events/left/events.h5"
RECTIFY_CANDIDATES = ("events/left/rectify_map.h5", "events/left/rectify_maps.h5")
BAG_NAME = "lidar_imu.bag"


def recording_name(seq: str) -> str:
    """DSEC recording of a sub-sequence: `zurich_city_04_a` -> `zurich_city_04`."""
    return re.sub(r"_[a-z]$", "", seq)


def is_dsec_sequence(path: Path) -> bool:
    return (path / EVENTS_FILE).is_file()


class DsecSequence:
    """A sequence in the DSEC on-disk layout; every ground-truth part is optional (None if absent).

    seq_dir: `<root>/<split>/<seq>`. config (None: the defaults): `rectify` serves camRect0
    coordinates (float32) instead of the raw sensor grid (uint16); `masks` says where the
    moving-object masks are. live: its events.h5 is still being recorded (`EventSlicer`).
    """

    def __init__(self, seq_dir: str | Path, config: DataConfig | None = None, live: bool = False):
        config = config or DataConfig()
        self.path = Path(seq_dir)
        self.name = self.path.name
        self.split = self.path.parent.name
        self.data_root = self.path.parent.parent
        self.rectify = config.rectify
        self.mask_config = config.masks
        self.slicer = EventSlicer(self.path / EVENTS_FILE, live)

    @cached_property
    def calibration(self) -> Calibration:
        return load_calibration(self.path)

    @cached_property
    def rectify_map(self) -> RectifyMap:
        for rel in RECTIFY_CANDIDATES:
            if (self.path / rel).is_file():
                return RectifyMap.load(self.path / rel)
        raise DataError(self.path / RECTIFY_CANDIDATES[0], "rectify map not found")

    @property
    def resolution(self) -> tuple[int, int]:
        return self.calibration.event_resolution

    @property
    def raw_resolution(self) -> tuple[int, int]:
        return self.calibration.cameras["cam0"].resolution

    @property
    def start_us(self) -> int:
        return self.slicer.start_us

    @property
    def end_us(self) -> int:
        return self.slicer.end_us

    @property
    def num_events(self) -> int:
        return self.slicer.num_events

    def events(self, t_start_us: int, t_end_us: int) -> Events:
        """Events in [t_start_us, t_end_us), rectified to camRect0 unless `rectify=False`."""
        events = self.slicer.get_events(t_start_us, t_end_us)
        w, h = self.raw_resolution
        if events["x"].size and (events["x"].max() >= w or events["y"].max() >= h):
            raise DataError(
                self.slicer.path,
                f"event coordinates up to ({events['x'].max()}, {events['y'].max()}) lie outside "
                f"the {w}x{h} sensor of the calibration",
            )
        if not self.rectify:
            return events
        width, height = self.resolution
        return self.rectify_map.rectify(events, width, height, drop_outside=True)

    def _optional(self, factory, *paths: str):
        if all((self.path / p).exists() for p in paths):
            return factory()
        return None

    @cached_property
    def images(self) -> ImageSequence | None:
        return self._optional(lambda: ImageSequence(self.path), "images/timestamps.txt")

    @cached_property
    def disparity(self) -> DisparityGT | None:
        return self._optional(lambda: DisparityGT(self.path), "disparity/timestamps.txt")

    @cached_property
    def flow_forward(self) -> FlowGT | None:
        return self._optional(lambda: FlowGT(self.path), "flow/forward_timestamps.txt")

    @cached_property
    def flow_backward(self) -> FlowGT | None:
        return self._optional(lambda: FlowGT(self.path, "backward"), "flow/backward_timestamps.txt")

    @property
    def masks_dir(self) -> Path:
        return Path(
            self.mask_config.dir.format(
                seq_dir=self.path, data_root=self.data_root, split=self.split, seq=self.name
            )
        )

    @cached_property
    def masks(self) -> MaskSequence | None:
        if not self.masks_dir.is_dir():
            return None
        cfg = self.mask_config
        return MaskSequence(self.masks_dir, cfg, self.calibration if cfg.view == "raw" else None)

    @cached_property
    def gt_poses(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(t_us, T_world_camRect0) from `gt/poses.txt` (synthetic data; DSEC has none)."""
        path = self.path / "gt" / "poses.txt"
        return read_tum(path) if path.is_file() else None

    def lidar_bag_candidates(self) -> list[Path]:
        """Where the recording's LiDAR/IMU bag may be (DSEC ships one per recording)."""
        rec = recording_name(self.name)
        root = self.data_root
        return [
            self.path / BAG_NAME,
            self.path / "lidar" / BAG_NAME,
            root / rec / BAG_NAME,
            root / "lidar" / rec / BAG_NAME,
            root / "data" / rec / BAG_NAME,
            root.parent / "data" / rec / BAG_NAME,
        ]

    @property
    def lidar_bag(self) -> Path | None:
        return next((p for p in self.lidar_bag_candidates() if p.is_file()), None)

    def summary(self) -> dict[str, Any]:
        duration_s = (self.end_us - self.start_us) / 1e6
        n = self.slicer.num_events
        masks = self.masks
        return {
            "format": "dsec",
            "path": str(self.path),
            "split": self.split,
            "time_range_us": [self.start_us, self.end_us],
            "duration_s": round(duration_s, 3),
            "num_events": n,
            "event_rate_mev_s": round(n / duration_s / 1e6, 3) if duration_s > 0 else 0.0,
            "resolution": list(self.resolution),
            "calibration": self.calibration.summary(),
            "images": len(self.images) if self.images else 0,
            "disparity_gt": len(self.disparity) if self.disparity else 0,
            "flow_gt": [
                len(self.flow_forward) if self.flow_forward else 0,
                len(self.flow_backward) if self.flow_backward else 0,
            ],
            "masks": len(masks) if masks else 0,
            "gt_poses": len(self.gt_poses[0]) if self.gt_poses else 0,
            "lidar_bag": str(self.lidar_bag) if self.lidar_bag else None,
        }
