"""DexYCB sequences (NVlabs, CVPR 2021) -> HandObjectClip.

Layout read: ``<root>/<subject>/<sequence>/meta.yml`` (serials, num_frames, extrinsics, ycb_ids,
ycb_grasp_ind, mano_sides), ``<root>/<subject>/<sequence>/<serial>/labels_%06d.npz`` (``joint_3d``
[1, 21, 3] metres in that camera's frame, MANO order, all -1 without a hand; ``pose_y``
[n_obj, 3, 4] object -> camera) and ``<root>/calibration/extrinsics_<name>/extrinsics.yml``
(``extrinsics[serial]`` camera -> master, ``extrinsics['apriltag']`` tag -> master). The z-up table
frame is the AprilTag's: p_table = inv(T_tag) · T_serial · p_cam, as NVlabs handover-sim does.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from lerobot_hop.datasets.clip import ClipError, ClipSource, HandObjectClip, Table
from lerobot_hop.datasets.interpolate import fill_gaps, fill_pose_gaps
from lerobot_hop.datasets.objects import YCB_VIDEO_OBJECTS
from lerobot_hop.datasets.sources._common import homogeneous, ycb_model_points
from lerobot_hop.datasets.sources.placement import DEFAULT_TABLE, place_on_table

DEXYCB_FPS = 30.0
DEXYCB_LICENCE = "DexYCB, CC BY-NC 4.0 (NVIDIA)"
# The table in the AprilTag frame: its top is z = 0; the extent is the toolkit's point-cloud crop.
TAG_FRAME_TABLE = Table(height=0.0, center_xy=(0.6, 0.3), size_xy=(1.2, 0.8))


def _extrinsic(values, clip_id: str, key: str) -> np.ndarray:
    try:
        mat = np.asarray(values, dtype=np.float64).reshape(3, 4)
    except (TypeError, ValueError):
        raise ClipError(clip_id, f"extrinsics[{key!r}] is not a 3x4 matrix") from None
    return homogeneous(mat[:, :3], mat[:, 3])


def load_dexycb_sequence(
    root: str | Path,
    sequence: str,
    serial: str | None = None,
    table: Table | None = DEFAULT_TABLE,
    target_xy: tuple[float, float] | None = None,
    models_dir: str | Path | None = None,
) -> HandObjectClip:
    """One DexYCB sequence (``"<subject>/<sequence>"``) seen from one camera (default: the first).

    The hand is the sequence's MANO hand (left hands stay left: call ``prepare(mirror_left=True)``);
    the object is the grasped one, ``ycb_ids[ycb_grasp_ind]``. Frames without a hand are filled
    by interpolation. With a ``table`` the tag frame is moved so the object starts on that table
    (above ``target_xy``); ``table=None`` keeps the AprilTag frame.
    """
    root = Path(root)
    clip_id = f"dexycb/{sequence}"
    seq_dir = root / sequence
    try:
        meta = yaml.safe_load((seq_dir / "meta.yml").read_text())
        serial = str(serial or meta["serials"][0])
        extr = yaml.safe_load(
            (root / "calibration" / f"extrinsics_{meta['extrinsics']}" / "extrinsics.yml").read_text()
        )
        num_frames = int(meta["num_frames"])
        ycb_id = int(meta["ycb_ids"][int(meta["ycb_grasp_ind"])])
        side = str(meta["mano_sides"][0])
    except (OSError, KeyError, IndexError, TypeError, ValueError, yaml.YAMLError) as error:
        raise ClipError(clip_id, f"cannot read DexYCB metadata: {error!r}") from None
    if ycb_id not in YCB_VIDEO_OBJECTS:
        raise ClipError(clip_id, f"unknown DexYCB object id {ycb_id}")
    name = YCB_VIDEO_OBJECTS[ycb_id]
    table_from_cam = np.linalg.inv(
        _extrinsic(extr["extrinsics"]["apriltag"], clip_id, "apriltag")
    ) @ _extrinsic(extr["extrinsics"].get(serial), clip_id, serial)

    joints = np.zeros((num_frames, 21, 3))
    poses = np.tile(np.eye(4), (num_frames, 1, 1))
    hand_seen = np.zeros(num_frames, dtype=bool)
    object_seen = np.zeros(num_frames, dtype=bool)
    grasp_ind = int(meta["ycb_grasp_ind"])
    for f in range(num_frames):
        path = seq_dir / serial / f"labels_{f:06d}.npz"
        try:
            with np.load(path) as label:
                joint_3d = np.asarray(label["joint_3d"], dtype=np.float64).reshape(-1, 21, 3)[0]
                pose_y = np.asarray(label["pose_y"], dtype=np.float64)[grasp_ind]
        except (OSError, KeyError, IndexError, ValueError) as error:
            raise ClipError(clip_id, f"cannot read {path.name}: {error!r}") from None
        if not np.all(joint_3d == -1):
            hand_seen[f] = True
            joints[f] = joint_3d @ table_from_cam[:3, :3].T + table_from_cam[:3, 3]
        if np.any(pose_y != 0):
            object_seen[f] = True
            poses[f] = table_from_cam @ homogeneous(pose_y[:, :3], pose_y[:, 3])
    if not hand_seen.any():
        raise ClipError(clip_id, f"no frame of camera {serial} shows the hand")
    if not object_seen.any():
        raise ClipError(clip_id, f"no frame of camera {serial} has the object pose")
    points, obj_licence, note = ycb_model_points(clip_id, name, Path(models_dir) if models_dir else None)
    timestamps = np.arange(num_frames) / DEXYCB_FPS
    missing = int((~hand_seen).sum())
    clip = HandObjectClip(
        keypoints=fill_gaps(joints, hand_seen),
        timestamps=timestamps,
        object_points=points,
        object_pose=fill_pose_gaps(poses, object_seen),
        side=side,
        source=ClipSource(
            dataset="dexycb",
            sequence_id=f"{sequence}/{serial}",
            object_name=name,
            licence=f"{DEXYCB_LICENCE}; {obj_licence}",
            notes="; ".join(
                n for n in (note, f"{missing} frames without a hand interpolated" if missing else "") if n
            ),
        ),
        table=TAG_FRAME_TABLE if table is None else None,
    )
    return clip if table is None else place_on_table(clip, table, target_xy, rest="object")


def dexycb_sequences(root: str | Path) -> list[str]:
    """All ``<subject>/<sequence>`` names under a DexYCB root (those with a meta.yml)."""
    root = Path(root)
    return sorted(str(p.parent.relative_to(root)) for p in root.glob("*/*/meta.yml"))
