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

from lerobot_hop.datasets.clip import ClipError, ClipSource, HandObjectClip, Table, read_npz, require_file
from lerobot_hop.datasets.objects import YCB_VIDEO_OBJECTS
from lerobot_hop.datasets.sources._common import observed_clip, rigid_transform, ycb_model_points
from lerobot_hop.datasets.sources.placement import DEFAULT_TABLE, place_on_table

DEXYCB_FPS = 30.0
DEXYCB_LICENCE = "DexYCB, CC BY-NC 4.0 (NVIDIA)"
# The table in the AprilTag frame: its top is z = 0; the extent is the toolkit's point-cloud crop.
TAG_FRAME_TABLE = Table(height=0.0, center_xy=(0.6, 0.3), size_xy=(1.2, 0.8))


class TupleSafeLoader(yaml.SafeLoader):
    """yaml.SafeLoader that also reads ``!!python/tuple`` (as a tuple), and nothing more.

    The DexYCB toolkit writes extrinsics with that tag and reads them with ``yaml.FullLoader``,
    which would also build other Python objects named in a file; plain SafeLoader rejects the tag.
    """


TupleSafeLoader.add_constructor(
    "tag:yaml.org,2002:python/tuple", lambda loader, node: tuple(loader.construct_sequence(node))
)


def read_yaml(clip_id: str, path: Path) -> dict:
    """A YAML mapping read with ``TupleSafeLoader``, or ClipError naming the file."""
    require_file(clip_id, path)
    try:
        value = yaml.load(path.read_text(), Loader=TupleSafeLoader)
    except (yaml.YAMLError, UnicodeDecodeError) as error:
        raise ClipError(clip_id, f"cannot read {path}: {error}") from None
    if not isinstance(value, dict):
        raise ClipError(clip_id, f"cannot read {path}: holds a {type(value).__name__}, not a mapping")
    return value


def _label_arrays(clip_id: str, path: Path, grasp_ind: int) -> tuple[np.ndarray | None, np.ndarray | None]:
    """(joints (21, 3) or None without a hand, object pose (4, 4) or None) of one labels file."""
    label = read_npz(clip_id, path)
    for key in ("joint_3d", "pose_y"):
        if key not in label or label[key].dtype.kind not in "iuf":
            raise ClipError(clip_id, f"{path}: no numeric {key!r} array")
    joint_3d, pose_y = label["joint_3d"].astype(np.float64), label["pose_y"].astype(np.float64)
    if joint_3d.shape not in ((1, 21, 3), (21, 3)):
        raise ClipError(clip_id, f"{path}: joint_3d has shape {joint_3d.shape}, expected (1, 21, 3)")
    if pose_y.ndim != 3 or pose_y.shape[1:] != (3, 4) or len(pose_y) <= grasp_ind:
        raise ClipError(clip_id, f"{path}: pose_y has shape {pose_y.shape}, expected (n > {grasp_ind}, 3, 4)")
    joints = joint_3d.reshape(21, 3)
    if np.all(joints == -1):
        joints = None
    elif not np.all(np.isfinite(joints)):
        raise ClipError(clip_id, f"{path}: joint_3d has NaN or inf values")
    pose = pose_y[grasp_ind]
    if np.all(pose == 0):
        return joints, None
    return joints, rigid_transform(clip_id, f"{path}: pose_y[{grasp_ind}]", pose)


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
    the object is the grasped one, ``ycb_ids[ycb_grasp_ind]``. Frames without a hand (or object
    pose) are trimmed at the ends and interpolated in between, marked in the clip's masks. With a
    ``table`` the tag frame is moved so the object starts on that table (above ``target_xy``);
    ``table=None`` keeps the AprilTag frame.
    """
    root = Path(root)
    clip_id = f"dexycb/{sequence}"
    seq_dir = root / sequence
    meta_path = seq_dir / "meta.yml"
    meta = read_yaml(clip_id, meta_path)
    try:
        serial = str(serial or meta["serials"][0])
        extr_path = root / "calibration" / f"extrinsics_{meta['extrinsics']}" / "extrinsics.yml"
        num_frames = int(meta["num_frames"])
        grasp_ind = int(meta["ycb_grasp_ind"])
        ycb_id = int(meta["ycb_ids"][grasp_ind])
        side = str(meta["mano_sides"][0])
    except (KeyError, IndexError, TypeError, ValueError) as error:
        raise ClipError(clip_id, f"{meta_path}: missing or bad field ({error!r})") from None
    if ycb_id not in YCB_VIDEO_OBJECTS:
        raise ClipError(clip_id, f"{meta_path}: unknown DexYCB object id {ycb_id}")
    if num_frames < 1 or grasp_ind < 0:
        raise ClipError(clip_id, f"{meta_path}: num_frames {num_frames}, ycb_grasp_ind {grasp_ind}")
    extrinsics = read_yaml(clip_id, extr_path).get("extrinsics")
    if not isinstance(extrinsics, dict):
        raise ClipError(clip_id, f"{extr_path}: no 'extrinsics' mapping")
    missing = [key for key in ("apriltag", serial) if key not in extrinsics]
    if missing:
        raise ClipError(clip_id, f"{extr_path}: no extrinsics for {missing}")
    tag, cam = (
        rigid_transform(clip_id, f"{extr_path}: extrinsics[{key!r}]", extrinsics[key])
        for key in ("apriltag", serial)
    )
    table_from_cam = np.linalg.inv(tag) @ cam

    joints = np.zeros((num_frames, 21, 3))
    poses = np.tile(np.eye(4), (num_frames, 1, 1))
    hand_seen = np.zeros(num_frames, dtype=bool)
    object_seen = np.zeros(num_frames, dtype=bool)
    for f in range(num_frames):
        joint, pose = _label_arrays(clip_id, seq_dir / serial / f"labels_{f:06d}.npz", grasp_ind)
        if joint is not None:
            hand_seen[f] = True
            joints[f] = joint @ table_from_cam[:3, :3].T + table_from_cam[:3, 3]
        if pose is not None:
            object_seen[f] = True
            poses[f] = table_from_cam @ pose
    name = YCB_VIDEO_OBJECTS[ycb_id]
    points, obj_licence, note = ycb_model_points(clip_id, name, Path(models_dir) if models_dir else None)
    clip = observed_clip(
        clip_id,
        str(seq_dir / serial),
        joints,
        hand_seen,
        poses,
        object_seen,
        np.arange(num_frames) / DEXYCB_FPS,
        points,
        ClipSource(
            dataset="dexycb",
            sequence_id=f"{sequence}/{serial}",
            object_name=name,
            licence=f"{DEXYCB_LICENCE}; {obj_licence}",
            notes=note,
        ),
        side=side,
        table=TAG_FRAME_TABLE if table is None else None,
    )
    return clip if table is None else place_on_table(clip, table, target_xy, rest="object")


def dexycb_sequences(root: str | Path) -> list[str]:
    """All ``<subject>/<sequence>`` names under a DexYCB root (those with a meta.yml)."""
    root = Path(root)
    return sorted(str(p.parent.relative_to(root)) for p in root.glob("*/*/meta.yml"))
