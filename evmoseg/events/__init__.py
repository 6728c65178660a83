"""Event representations. Each is a stateless callable `(events, t_start_us, t_end_us) -> (C, H, W)`
with a `num_channels` attribute, and returns zeros for an empty window."""

from typing import Literal

from pydantic import Field

from evmoseg.config import Config
from evmoseg.events.array import Events, empty_events, num_events, polarity_to_sign, select
from evmoseg.events.frame_stack import (
    EventFrameStack,
    count_factor,
    event_frame_stack,
    event_frame_stack_torch,
)
from evmoseg.events.reversal import reverse_events
from evmoseg.events.voxel_grid import VoxelGrid, voxel_grid


class EventsConfig(Config):
    """Representation of one window: the paper uses a 10-bin event frame stack."""

    representation: Literal["frame_stack", "voxel_grid"] = "frame_stack"
    num_bins: int = Field(10, ge=1)
    per_polarity: bool = False


def build_representation(
    config: EventsConfig, height: int, width: int
) -> EventFrameStack | VoxelGrid:
    """The representation the config names, for (height, width) images."""
    if config.representation == "voxel_grid":
        return VoxelGrid(config.num_bins, height, width)
    return EventFrameStack(config.num_bins, height, width, config.per_polarity)


__all__ = [
    "EventFrameStack",
    "Events",
    "EventsConfig",
    "VoxelGrid",
    "build_representation",
    "empty_events",
    "count_factor",
    "event_frame_stack",
    "event_frame_stack_torch",
    "num_events",
    "polarity_to_sign",
    "reverse_events",
    "select",
    "voxel_grid",
]
