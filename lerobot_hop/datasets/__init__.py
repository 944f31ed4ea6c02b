"""Hand-object clips: the data model, dataset loaders and the synthetic generator."""

from lerobot_hop.datasets.clip import (
    HAND_BONES,
    KEYPOINT_NAMES,
    KEYPOINT_PARENTS,
    ClipError,
    ClipSource,
    HandObjectClip,
    Table,
)

__all__ = [
    "HAND_BONES",
    "KEYPOINT_NAMES",
    "KEYPOINT_PARENTS",
    "ClipError",
    "ClipSource",
    "HandObjectClip",
    "Table",
]
