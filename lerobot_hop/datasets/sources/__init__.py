"""Loaders from real hand-object datasets and video-pipeline outputs into HandObjectClip."""

from lerobot_hop.datasets.sources.dexycb import load_dexycb_sequence
from lerobot_hop.datasets.sources.ho3d import load_ho3d_sequence
from lerobot_hop.datasets.sources.pipeline_npz import load_pipeline_npz
from lerobot_hop.datasets.sources.placement import place_on_table, world_from_camera_up

__all__ = [
    "load_dexycb_sequence",
    "load_ho3d_sequence",
    "load_pipeline_npz",
    "place_on_table",
    "world_from_camera_up",
]
