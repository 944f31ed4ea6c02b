"""The generic .npz for outputs of video pipelines (e.g. HaMeR hands + MCC-HO objects).

Schema ``hop-pipeline/1`` (documented in the README, section "Hand-object clips"):

required  keypoints      (T, 21, 3) hand keypoints, OpenPose/MANO order, metres (see units)
          timestamps (T,) seconds, or fps (scalar)
          object_points  (N, 3) object surface points in the object frame, with object_pose
                         (T, 4, 4) frame-from-object; or (T, N, 3) the same N points per frame
                         (point i is the same surface point in every frame): poses are fitted
optional  valid          (T,) bool, False where the pipeline found no hand
          object_valid   (T,) bool, False where it found no object
                         (unobserved frames are trimmed at the ends, interpolated and marked between)
          frame          "camera" (OpenCV: x right, y down, z forward; default) or "world" (z up)
          camera_to_world (4, 4) for frame="camera"; without it the camera is assumed upright
          units          "m" (default) or "mm"
          joint_order    "openpose" (default, = MANO order here) or "mano_native" (HO-3D order)
          side           "right" (default) or "left"
          dataset, sequence_id, object_name, licence   strings for provenance
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lerobot_hop.datasets.clip import ClipError, ClipSource, HandObjectClip, Table, read_npz
from lerobot_hop.datasets.sources._common import homogeneous, naming, observed_clip, rigid_transform
from lerobot_hop.datasets.sources.ho3d import HO3D_TO_MANO
from lerobot_hop.datasets.sources.placement import (
    DEFAULT_TABLE,
    place_on_table,
    transform_clip,
    world_from_camera_up,
)


def fit_rigid(reference: np.ndarray, observed: np.ndarray) -> np.ndarray:
    """Least-squares rigid transforms (T, 4, 4) taking reference points (N, 3) onto observed (T, N, 3)
    (Kabsch, without scaling)."""
    ref_c = reference.mean(axis=0)
    obs_c = observed.mean(axis=1)
    h = np.einsum("ni,tnj->tij", reference - ref_c, observed - obs_c[:, None])
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(np.einsum("tij,tjk->tik", u, vt)))
    fix = np.tile(np.eye(3), (len(observed), 1, 1))
    fix[:, 2, 2] = d
    rot = np.einsum("tji,tjk,tlk->til", vt, fix, u)  # V diag(1,1,d) U^T
    return homogeneous(rot, obs_c - np.einsum("tij,j->ti", rot, ref_c))


def _text(data, key: str, default: str) -> str:
    return str(data[key]) if key in data else default


def _numeric(data, key: str, clip_id: str) -> np.ndarray:
    """A stored array as float64, or ClipError when it holds no finite numbers of a numeric type."""
    value = data[key]
    if value.dtype.kind not in "biuf":
        raise ClipError(clip_id, f"{key} must be numeric, got dtype {value.dtype}")
    value = value.astype(np.float64)
    if key not in ("keypoints", "object_points") and not np.all(np.isfinite(value)):
        raise ClipError(clip_id, f"{key} has NaN or inf values")
    return value


def _mask(data, key: str, t: int, clip_id: str) -> np.ndarray:
    if key not in data:
        return np.ones(t, dtype=bool)
    mask = _numeric(data, key, clip_id) != 0
    if mask.shape != (t,):
        raise ClipError(clip_id, f"{key} must have shape ({t},), got {mask.shape}")
    return mask


def load_pipeline_npz(
    path: str | Path, table: Table | None = DEFAULT_TABLE, target_xy: tuple[float, float] | None = None
) -> HandObjectClip:
    """A clip from a ``hop-pipeline/1`` file; camera-frame results are made z-up and put on the table."""
    path = Path(path)
    with naming(path):
        return _pipeline_clip(path, f"npz/{path.stem}", table, target_xy)


def _pipeline_clip(
    path: Path, clip_id: str, table: Table | None, target_xy: tuple[float, float] | None
) -> HandObjectClip:
    data = read_npz(clip_id, path)
    for key in ("keypoints", "object_points"):
        if key not in data:
            raise ClipError(clip_id, f"missing required array {key!r}")
    keypoints = _numeric(data, "keypoints", clip_id)  # may hold NaN where `valid` is False
    points = _numeric(data, "object_points", clip_id)
    if keypoints.ndim != 3 or keypoints.shape[1:] != (21, 3):
        raise ClipError(clip_id, f"keypoints must have shape (T, 21, 3), got {keypoints.shape}")
    t = len(keypoints)
    units = _text(data, "units", "m")
    if units not in ("m", "mm"):
        raise ClipError(clip_id, f"units must be 'm' or 'mm', got {units!r}")
    scale = 0.001 if units == "mm" else 1.0
    keypoints = keypoints * scale
    order = _text(data, "joint_order", "openpose")
    if order == "mano_native":
        keypoints = keypoints[:, HO3D_TO_MANO]
    elif order != "openpose":
        raise ClipError(clip_id, f"joint_order must be 'openpose' or 'mano_native', got {order!r}")
    if "timestamps" in data:
        timestamps = _numeric(data, "timestamps", clip_id)
    elif "fps" in data and np.ndim(data["fps"]) == 0 and _numeric(data, "fps", clip_id) > 0:
        timestamps = np.arange(t) / float(data["fps"])
    else:
        raise ClipError(clip_id, "needs timestamps (T,) or a positive scalar fps")
    if timestamps.shape != (t,):
        raise ClipError(clip_id, f"timestamps must have shape ({t},), got {timestamps.shape}")
    hand_seen, object_seen = _mask(data, "valid", t, clip_id), _mask(data, "object_valid", t, clip_id)
    if points.ndim == 3:
        if points.shape[0] != t or points.shape[2] != 3:
            raise ClipError(clip_id, f"per-frame object_points must be (T, N, 3), got {points.shape}")
        points = points * scale
        if not np.all(np.isfinite(points[object_seen])) or not object_seen.any():
            raise ClipError(clip_id, "object_points has NaN or inf values in observed frames")
        first = points[np.argmax(object_seen)]
        reference = first - first.mean(axis=0)
        pose = np.tile(np.eye(4), (t, 1, 1))
        pose[object_seen] = fit_rigid(reference, points[object_seen])
        points = reference
    elif "object_pose" in data:
        pose = _numeric(data, "object_pose", clip_id)
        if pose.shape != (t, 4, 4):
            raise ClipError(clip_id, f"object_pose must be (T, 4, 4), got {pose.shape}")
        points = points * scale
        pose[:, :3, 3] *= scale
    else:
        raise ClipError(clip_id, "object_points (N, 3) needs object_pose (T, 4, 4); or give (T, N, 3) points")
    clip = observed_clip(
        clip_id,
        str(path),
        keypoints,
        hand_seen,
        pose,
        object_seen,
        timestamps,
        points,
        ClipSource(
            dataset=_text(data, "dataset", "pipeline"),
            sequence_id=_text(data, "sequence_id", path.stem),
            object_name=_text(data, "object_name", "unknown"),
            licence=_text(data, "licence", "unknown (user-provided video)"),
        ),
        side=_text(data, "side", "right"),
    )
    frame = _text(data, "frame", "camera")
    if frame == "world":
        return clip if table is None else place_on_table(clip, table, target_xy, rest="lowest")
    if frame != "camera":
        raise ClipError(clip_id, f"frame must be 'camera' or 'world', got {frame!r}")
    world = (
        rigid_transform(clip_id, "camera_to_world", _numeric(data, "camera_to_world", clip_id))
        if "camera_to_world" in data
        else world_from_camera_up()
    )
    clip = transform_clip(clip, world)
    return clip if table is None else place_on_table(clip, table, target_xy, rest="lowest")
