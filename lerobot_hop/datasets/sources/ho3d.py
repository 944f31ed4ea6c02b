"""HO-3D sequences (Hampali et al., CVPR 2020) -> HandObjectClip.

Layout read: ``<root>/<split>/<SEQ>/meta/XXXX.pkl`` per frame, a pickled dict with
``handJoints3D`` (21, 3) metres in an OpenGL camera frame (y up, z backwards: flip y and z for
OpenCV) in MANO's native joint order (reordered here to MANO/OpenPose order), ``objRot`` (3, 1)
axis-angle and ``objTrans`` (3,) object -> camera in the same OpenGL frame, and ``objName``.
The files carry no camera extrinsics: give ``world_from_camera`` (OpenCV camera -> z-up world), or
the loader assumes an upright camera (``world_from_camera_up``) and places the scene on the table.
"""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np

from lerobot_hop.datasets.clip import ClipError, ClipSource, HandObjectClip, Table
from lerobot_hop.datasets.interpolate import fill_gaps, fill_pose_gaps
from lerobot_hop.datasets.sources._common import axis_angle_to_matrix, homogeneous, ycb_model_points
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


def _frame_arrays(meta: dict) -> tuple[np.ndarray | None, np.ndarray | None, str | None]:
    joints, rot, trans = meta.get("handJoints3D"), meta.get("objRot"), meta.get("objTrans")
    joints = None if joints is None else np.asarray(joints, dtype=np.float64)
    if joints is not None and joints.shape != (21, 3):
        joints = None  # evaluation-split frames carry only the root joint
    pose = None
    if rot is not None and trans is not None:
        pose = homogeneous(axis_angle_to_matrix(rot)[0], np.asarray(trans, dtype=np.float64).reshape(3))
    return joints, pose, meta.get("objName")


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
    files = sorted((Path(root) / split / sequence / "meta").glob("*.pkl"))
    if not files:
        raise ClipError(clip_id, f"no meta/*.pkl under {Path(root) / split / sequence}")
    n = len(files)
    joints, poses = np.zeros((n, 21, 3)), np.tile(np.eye(4), (n, 1, 1))
    hand_seen, object_seen = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
    names: set[str] = set()
    for i, path in enumerate(files):
        try:
            with path.open("rb") as f:
                meta = pickle.load(f, encoding="latin1")
            j, pose, name = _frame_arrays(meta)
        except (OSError, pickle.UnpicklingError, EOFError, AttributeError, TypeError, ValueError) as error:
            raise ClipError(clip_id, f"cannot read {path.name}: {error!r}") from None
        if j is not None and np.all(np.isfinite(j)):
            hand_seen[i], joints[i] = True, j[HO3D_TO_MANO] @ OPENGL_TO_OPENCV[:3, :3]
        if pose is not None and np.all(np.isfinite(pose)):
            object_seen[i], poses[i] = True, OPENGL_TO_OPENCV @ pose
        if name:
            names.add(str(name))
    if not hand_seen.any() or not object_seen.any():
        raise ClipError(clip_id, "no frame has both 21 hand joints and an object pose")
    if len(names) != 1:
        raise ClipError(clip_id, f"expected one object name in the sequence, got {sorted(names)}")
    name = names.pop()
    points, obj_licence, note = ycb_model_points(clip_id, name, Path(models_dir) if models_dir else None)
    camera_clip = HandObjectClip(
        keypoints=fill_gaps(joints, hand_seen),
        timestamps=np.arange(n) / fps,
        object_points=points,
        object_pose=fill_pose_gaps(poses, object_seen),
        side="right",
        source=ClipSource(
            dataset="ho3d",
            sequence_id=f"{split}/{sequence}",
            object_name=name,
            licence=f"{HO3D_LICENCE}; {obj_licence}",
            notes="; ".join(
                x for x in (note, "" if world_from_camera is not None else "up assumed from camera") if x
            ),
        ),
    )
    world = (
        world_from_camera_up() if world_from_camera is None else np.asarray(world_from_camera, dtype=float)
    )
    clip = transform_clip(camera_clip, world)
    return clip if table is None else place_on_table(clip, table, target_xy, rest="lowest")


def ho3d_sequences(root: str | Path, split: str = "train") -> list[str]:
    return sorted(p.parent.name for p in (Path(root) / split).glob("*/meta"))
