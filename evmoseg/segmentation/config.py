"""The config of a segmentation run (`python -m evmoseg.segment`, evmoseg.segmentation.run)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from evmoseg.config import Config
from evmoseg.data.windows import SlicerConfig


class PoseRefinementConfig(Config):
    """Contrast-maximisation refinement of the pose net's window motion (0 iterations: off)."""

    iterations: int = Field(10, ge=0)  # gradient evaluations (steps) per window
    first_step: float = Field(0.25, gt=0)  # the steps' first size, in the units below
    max_step: float = Field(2.0, gt=0)  # the largest step (units)
    max_offset: float = Field(8.0, gt=0)  # how far a parameter may move from the net's (units)
    # camera axes whose rotation is refined: 0 x right, 1 y down, 2 z forward
    rotation_axes: list[Literal[0, 1, 2]] = [1]
    speed: bool = True  # also refine the translation's length (direction kept)
    rotation_step_rad: float = Field(0.01, gt=0)  # one unit of the rotation parameters
    log_speed_step: float = Field(0.1, gt=0)  # one unit of the log-length parameter
    mask_dilation_px: int = Field(2, ge=0)  # moving-mask margin excluded (model pixels)
    # a refined axis keeps the net's rotation unless the refined one exceeds this (rad/window)
    rotation_gate_rad: float = Field(0.008, ge=0)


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
    # prepare the next window (its events and the networks before the segmentation net) in a
    # second thread while this one is finished, torch on half the threads in each
    prepare_ahead: bool = True
    stream: StreamConfig = StreamConfig()
