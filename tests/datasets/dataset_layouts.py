"""Small DexYCB, HO-3D and pipeline-npz fixtures in the real on-disk layouts, and ways to break them."""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import yaml
from dataset_helpers import box_points, hand_trajectory, object_trajectory, random_transform
from scipy.spatial.transform import Rotation

from lerobot_hop.datasets.sources.ho3d import HO3D_TO_MANO

T = 30
DEXYCB_SEQUENCE = "20200709-subject-01/20200709_141754"
DEXYCB_SERIALS = ("836212060125", "839512060362")
CORRUPTIONS = ("empty", "truncated", "junk")


def apply(transform: np.ndarray, points: np.ndarray) -> np.ndarray:
    return points @ transform[:3, :3].T + transform[:3, 3]


def corrupt(path: Path, kind: str) -> None:
    """Damage a file the way downloads and disks do: empty, cut in half, or overwritten."""
    data = path.read_bytes()
    path.write_bytes({"empty": b"", "truncated": data[: len(data) // 2], "junk": b"\x80garbage" * 8}[kind])


def write_dexycb(
    root: Path,
    sequence: str = DEXYCB_SEQUENCE,
    side: str = "right",
    hidden=(3, 4),
    object_hidden=(),
    grasp_ind: int = 1,
    scale: float = 1.0,
    tagged: bool = False,
):
    """One sequence, two cameras; ground truth (hand (T, 21, 3), object (T, 4, 4)) in the AprilTag
    (table) frame. ``scale`` 1000 writes millimetres; ``tagged`` writes the extrinsics as
    ``!!python/tuple`` lists, as the DexYCB toolkit does."""
    rng = np.random.default_rng(1)
    tag = random_transform(rng)
    cams = {s: random_transform(rng) for s in DEXYCB_SERIALS}
    calibration = root / "calibration" / "extrinsics_20200702-afternoon"
    if not calibration.exists():
        extrinsics = {s: m[:3].ravel().tolist() for s, m in cams.items()} | {
            "apriltag": tag[:3].ravel().tolist()
        }
        if tagged:
            extrinsics = {k: tuple(v) for k, v in extrinsics.items()}
        calibration.mkdir(parents=True)
        dump = yaml.dump if tagged else yaml.safe_dump  # yaml.dump tags tuples as !!python/tuple
        (calibration / "extrinsics.yml").write_text(
            dump({"extrinsics": extrinsics, "master": DEXYCB_SERIALS[0]})
        )
    seq = root / sequence
    meta = {
        "serials": list(DEXYCB_SERIALS),
        "num_frames": T,
        "extrinsics": "20200702-afternoon",
        "ycb_ids": [4, 1, 9],
        "ycb_grasp_ind": grasp_ind,
        "mano_sides": [side],
        "mano_calib": ["20200709-subject-01_right"],
    }
    seq.mkdir(parents=True)
    (seq / "meta.yml").write_text(yaml.safe_dump(meta))
    hand = hand_trajectory(T, start=(0.3, 0.2, 0.1))
    obj = object_trajectory(T, start=(0.35, 0.25, 0.0))
    for serial in DEXYCB_SERIALS:
        cam_from_table = np.linalg.inv(cams[serial]) @ tag
        (seq / serial).mkdir()
        for f in range(T):
            joint = apply(cam_from_table, hand[f])[None] * scale if f not in hidden else -np.ones((1, 21, 3))
            pose_y = np.stack([(cam_from_table @ obj[f])[:3]] * 3)
            pose_y[:, :, 3] *= scale
            if f in object_hidden:
                pose_y[grasp_ind] = 0.0
            np.savez(
                seq / serial / f"labels_{f:06d}.npz",
                seg=np.zeros((4, 4), np.uint8),
                pose_y=pose_y.astype(np.float32),
                pose_m=np.zeros((1, 51), np.float32),
                joint_3d=joint.astype(np.float32),
                joint_2d=np.zeros((1, 21, 2), np.float32),
            )
    return hand, obj


def write_ho3d(root: Path, sequence: str = "MC1", missing=(5,), object_missing=(), scale: float = 1.0):
    """Per-frame meta pickles in HO-3D's OpenGL camera frame and MANO-native joint order; returns
    the ground truth (hand, object) in the OpenCV camera frame, MANO order."""
    hand = hand_trajectory(T, start=(0.0, 0.05, 0.5))
    obj = object_trajectory(T, start=(0.02, 0.08, 0.52))
    flip = np.diag([1.0, -1.0, -1.0])
    native = np.empty_like(hand)
    native[:, HO3D_TO_MANO] = hand
    meta_dir = root / "train" / sequence / "meta"
    meta_dir.mkdir(parents=True)
    for f in range(T):
        pose_gl = np.diag([1.0, -1.0, -1.0, 1.0]) @ obj[f]
        meta = {
            "handJoints3D": None if f in missing else native[f] @ flip * scale,
            "objRot": None
            if f in object_missing
            else Rotation.from_matrix(pose_gl[:3, :3]).as_rotvec()[:, None],
            "objTrans": pose_gl[:3, 3] * scale,
            "objName": "006_mustard_bottle",
            "camMat": np.eye(3),
        }
        with (meta_dir / f"{f:04d}.pkl").open("wb") as fh:
            pickle.dump(meta, fh)
    return hand, obj


def write_pipeline_npz(path: Path, units: str = "m", **overrides) -> None:
    """A healthy hop-pipeline/1 file (world frame, hand and object in contact)."""
    scale = 1000.0 if units == "mm" else 1.0
    arrays = {
        "keypoints": hand_trajectory(T, start=(0.5, 0.0, 0.12)) * scale,
        "fps": 30.0,
        "object_points": box_points(60) * scale,
        "object_pose": object_trajectory(T, start=(0.55, 0.0, 0.05)),
        "frame": "world",
        "units": units,
    }
    arrays["object_pose"][:, :3, 3] *= scale
    np.savez(path, **(arrays | overrides))
