"""The config of a segmentation run (`python -m evmoseg.segment`, evmoseg.segmentation.run)."""

from __future__ import annotations

from pydantic import Field

from evmoseg.config import Config
from evmoseg.data.windows import SlicerConfig
from evmoseg.pose_refinement import PoseRefinementConfig


class StreamConfig(Config):
    """`segment --stream`: how long to wait for the recording to appear, how often the live
    events.h5 is polled, and how long it may stay unchanged before the recording counts as
    ended."""

    wait_s: float = Field(60.0, gt=0)
    poll_ms: int = Field(10, gt=0)
    idle_s: float = Field(5.0, gt=0)


class SegmentConfig(Config):
    """Root config of `python -m evmoseg.segment`."""

    slicer: SlicerConfig = SlicerConfig()
    # previous windows used as memory (None: the checkpoint's)
    tam_memory: int | None = Field(None, ge=1)
    # moving where the probability reaches it (None: the checkpoint's, calibrated on its
    # validation split)
    mask_threshold: float | None = Field(None, ge=0, le=1)
    save_depth_flow: bool = False
    oracle_motion: bool = False  # GT depth + pose for the motion compensation (upper bound)
    oracle_flow: bool = False  # GT flow instead of the flow net
    oracle_tolerance_us: int = Field(5000, ge=0)  # how far the GT may be from the window's ends
    # the pose net's window motions refined by contrast maximisation for odometry_events.txt
    # (pose_refinement.iterations=0: the net's own)
    pose_refinement: PoseRefinementConfig = PoseRefinementConfig()
    device: str = "cpu"
    stream: StreamConfig = StreamConfig()
