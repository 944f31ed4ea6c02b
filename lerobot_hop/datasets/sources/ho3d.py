"""HO-3D sequences (Hampali et al., CVPR 2020) -> HandObjectClip.

Layout read: ``<root>/<split>/<SEQ>/meta/XXXX.pkl`` per frame, a pickled dict with
``handJoints3D`` (21, 3) metres in an OpenGL camera frame (y up, z backwards: flip y and z for
OpenCV) in MANO's native joint order (reordered here to MANO/OpenPose order), ``objRot`` (3, 1)
axis-angle and ``objTrans`` (3,) object -> camera in the same OpenGL frame, and ``objName``.
The files carry no camera extrinsics: give ``world_from_camera`` (OpenCV camera -> z-up world), or
the loader assumes an upright camera (``world_from_camera_up``) and places the scene on the table.
Frames without ``handJoints3D`` (None, or only the root joint in the evaluation split) or without
an object pose count as unobserved.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lerobot_hop.datasets.clip import ClipError, ClipSource, HandObjectClip, Table
from lerobot_hop.datasets.sources._common import (
    axis_angle_to_matrix,
    homogeneous,
    observed_clip,
    read_pickle,
    rigid_transform,
    ycb_model_points,
)
from lerobot_hop.datasets.sources.placement import (
    DEFAULT_TABLE,
    place_on_table,
    transform_clip,
    world_from_camera_up,
)

HO3D_TO_MANO = [0, 13, 14, 15, 16, 1, 2, 3, 17, 4, 5, 6, 18, 10, 11, 12, 19, 7, 8, 9, 20]
OPENGL_TO_OPENCV = np.diag([1.0, -1.0, -1.0, 1.0])
HO3D_FPS = 30.0
HO3D_LICENCE = "HO-3D (TU Graz), research use under the dataset's terms"


def _array(clip_id: str, path: Path, meta: dict, key: str) -> np.ndarray | None:
    value = meta.get(key)
    if value is None:
        return None
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ClipError(clip_id, f"{path}: {key} is not numeric") from None
    return array if np.all(np.isfinite(array)) else None


def _frame_arrays(clip_id: str, path: Path) -> tuple[np.ndarray | None, np.ndarray | None, str | None]:
    """(joints (21, 3) or None, object pose (4, 4) or None, object name) of one meta file, in
    HO-3D's OpenGL camera frame and joint order."""
    meta = read_pickle(clip_id, path)
    joints = _array(clip_id, path, meta, "handJoints3D")
    if joints is not None and joints.shape != (21, 3):
        if joints.size != 3:  # evaluation-split frames carry only the root joint
            raise ClipError(clip_id, f"{path}: handJoints3D has shape {joints.shape}, expected (21, 3)")
        joints = None
    rot, trans = _array(clip_id, path, meta, "objRot"), _array(clip_id, path, meta, "objTrans")
    pose = None
    if rot is not None and trans is not None:
        if rot.size != 3 or trans.size != 3:
            raise ClipError(
                clip_id, f"{path}: objRot {rot.shape} and objTrans {trans.shape} must hold 3 values each"
            )
        pose = homogeneous(axis_angle_to_matrix(rot)[0], trans.reshape(3))
    name = meta.get("objName")
    return joints, pose, None if name is None else str(name)


def load_ho3d_sequence(
    root: str | Path,
    sequence: str,
    split: str = "train",
    world_from_camera: np.ndarray | None = None,
    table: Table | None = DEFAULT_TABLE,
    target_xy: tuple[float, float] | None = None,
    models_dir: str | Path | None = None,
    fps: float = HO3D_FPS,
) -> HandObjectClip:
    """One HO-3D sequence as a right-hand clip in a z-up world.

    Without ``world_from_camera`` the camera is assumed upright (image up = world up). With a
    ``table`` the scene is then translated so the object starts above ``target_xy`` and nothing
    is below the table top (HO-3D objects are often in the air from the first frame).
    """
    clip_id = f"ho3d/{sequence}"
    meta_dir = Path(root) / split / sequence / "meta"
    files = sorted(meta_dir.glob("*.pkl"))
    if not files:
        raise ClipError(clip_id, f"no meta/*.pkl under {meta_dir.parent}")
    world = (
        world_from_camera_up()
        if world_from_camera is None
        else rigid_transform(clip_id, "world_from_camera", world_from_camera)
    )
    n = len(files)
    joints, poses = np.zeros((n, 21, 3)), np.tile(np.eye(4), (n, 1, 1))
    hand_seen, object_seen = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
    names: set[str] = set()
    for i, path in enumerate(files):
        j, pose, name = _frame_arrays(clip_id, path)
        if j is not None:
            hand_seen[i], joints[i] = True, j[HO3D_TO_MANO] @ OPENGL_TO_OPENCV[:3, :3]
        if pose is not None:
            object_seen[i], poses[i] = True, OPENGL_TO_OPENCV @ pose
        if name:
            names.add(name)
    if len(names) != 1:
        raise ClipError(clip_id, f"{meta_dir}: expected one objName in the sequence, got {sorted(names)}")
    name = names.pop()
    points, obj_licence, note = ycb_model_points(clip_id, name, Path(models_dir) if models_dir else None)
    camera_clip = observed_clip(
        clip_id,
        str(meta_dir),
        joints,
        hand_seen,
        poses,
        object_seen,
        np.arange(n) / fps,
        points,
        ClipSource(
            dataset="ho3d",
            sequence_id=f"{split}/{sequence}",
            object_name=name,
            licence=f"{HO3D_LICENCE}; {obj_licence}",
            notes=note,
        ).noted(
            "camera pose: world_from_camera given"
            if world_from_camera is not None
            else "camera pose: up assumed from camera (no world_from_camera)"
        ),
    )
    clip = transform_clip(camera_clip, world)
    return clip if table is None else place_on_table(clip, table, target_xy, rest="lowest")


def ho3d_sequences(root: str | Path, split: str = "train") -> list[str]:
    return sorted(p.parent.name for p in (Path(root) / split).glob("*/meta"))
