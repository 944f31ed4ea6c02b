"""Putting observed clips into the robot's workspace (world = robot base frame, z up).

Datasets record hands in a camera or calibration frame. Retargeting needs the scene where the
robot could reach it: ``world_from_camera_up`` makes a z-up frame from a camera whose image "up"
is roughly the world's (the usual case for a tripod or head camera), and ``place_on_table`` moves a
z-up clip rigidly so the object starts at a chosen spot on the table.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from lerobot_hop.datasets.clip import HandObjectClip, Table

DEFAULT_TABLE = Table()  # the scene convention: top at z = 0, centre 0.65 m ahead of the robot
TABLE_CLEARANCE = 0.012  # joint centres of a hand lying on the table are ~1 cm above it


def world_from_camera_up(up_in_camera: tuple[float, float, float] = (0.0, -1.0, 0.0)) -> np.ndarray:
    """A z-up world-from-camera rotation (4x4) for an OpenCV camera (x right, y down, z forward)
    whose world "up" direction, in camera coordinates, is ``up_in_camera``; world x is the
    camera's viewing direction made horizontal."""
    up = np.asarray(up_in_camera, dtype=float)
    up /= np.linalg.norm(up)
    forward = np.array([0.0, 0.0, 1.0]) - up[2] * up
    if np.linalg.norm(forward) < 1e-6:  # looking straight down: use image up as forward
        forward = np.array([0.0, -1.0, 0.0]) - up[1] * up
    forward /= np.linalg.norm(forward)
    camera_from_world = np.stack([forward, np.cross(up, forward), up], axis=1)  # world axes in camera
    out = np.eye(4)
    out[:3, :3] = camera_from_world.T
    return out


def transform_clip(clip: HandObjectClip, world_from_frame: np.ndarray) -> HandObjectClip:
    """Apply a rigid transform to everything observed in the clip."""
    rot, trans = world_from_frame[:3, :3], world_from_frame[:3, 3]
    return replace(
        clip, keypoints=clip.keypoints @ rot.T + trans, object_pose=world_from_frame @ clip.object_pose
    )


def place_on_table(
    clip: HandObjectClip,
    table: Table = DEFAULT_TABLE,
    target_xy: tuple[float, float] | None = None,
    rest: str = "object",
) -> HandObjectClip:
    """Translate a z-up clip so its object starts above ``target_xy`` (default: the table centre).

    rest="object": the object's lowest point at the first frame touches the table (sources where
    the object starts on a support, e.g. DexYCB); rest="lowest": the lowest hand keypoint or object
    point over the whole clip is TABLE_CLEARANCE above it (sources without a table, e.g. HO-3D).
    """
    xy = np.asarray(table.center_xy if target_xy is None else target_xy, dtype=float)
    first = clip.object_points_world(0)
    if rest == "object":
        dz = table.height - first[:, 2].min()
    elif rest == "lowest":
        lowest = min(clip.keypoints[..., 2].min(), clip.object_points_world()[..., 2].min())
        dz = table.height + TABLE_CLEARANCE - lowest
    else:
        raise ValueError(f"rest must be 'object' or 'lowest', got {rest!r}")
    shift = np.eye(4)
    shift[:3, 3] = [*(xy - first[:, :2].mean(axis=0)), dz]
    return replace(transform_clip(clip, shift), table=table)
