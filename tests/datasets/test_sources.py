"""Dataset loaders, each on small fixture files written in that dataset's real layout."""

import pickle

import numpy as np
import pytest
import yaml
from dataset_helpers import box_points, hand_trajectory, object_trajectory, random_transform
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy.spatial.transform import Rotation

from lerobot_hop.datasets import ClipError, Table
from lerobot_hop.datasets.sources import load_dexycb_sequence, load_ho3d_sequence, load_pipeline_npz
from lerobot_hop.datasets.sources.ho3d import HO3D_TO_MANO
from lerobot_hop.datasets.sources.pipeline_npz import fit_rigid

T = 30


def apply(transform, points):
    return points @ transform[:3, :3].T + transform[:3, 3]


# --- DexYCB -------------------------------------------------------------------------------------


def write_dexycb(root, side="right", hidden=(3, 4), grasp_ind=1):
    """One sequence, two cameras; ground truth in the AprilTag (table) frame."""
    rng = np.random.default_rng(1)
    serials = ["836212060125", "839512060362"]
    tag = random_transform(rng)
    cams = {s: random_transform(rng) for s in serials}
    extrinsics = {s: m[:3].ravel().tolist() for s, m in cams.items()} | {"apriltag": tag[:3].ravel().tolist()}
    (root / "calibration" / "extrinsics_20200702-afternoon").mkdir(parents=True)
    (root / "calibration" / "extrinsics_20200702-afternoon" / "extrinsics.yml").write_text(
        yaml.safe_dump({"extrinsics": extrinsics, "master": serials[0]})
    )
    seq = root / "20200709-subject-01" / "20200709_141754"
    meta = {
        "serials": serials,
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
    for serial in serials:
        cam_from_table = np.linalg.inv(cams[serial]) @ tag
        (seq / serial).mkdir()
        for f in range(T):
            joint = apply(cam_from_table, hand[f])[None] if f not in hidden else -np.ones((1, 21, 3))
            pose_y = np.stack([(cam_from_table @ obj[f])[:3]] * 3).astype(np.float32)
            np.savez(
                seq / serial / f"labels_{f:06d}.npz",
                seg=np.zeros((4, 4), np.uint8),
                pose_y=pose_y,
                pose_m=np.zeros((1, 51), np.float32),
                joint_3d=joint.astype(np.float32),
                joint_2d=np.zeros((1, 21, 2), np.float32),
            )
    return hand, obj


def test_dexycb_gives_table_frame_keypoints_and_grasped_object(tmp_path):
    hand, obj = write_dexycb(tmp_path, hidden=(3, 4))
    clip = load_dexycb_sequence(
        tmp_path, "20200709-subject-01/20200709_141754", serial="839512060362", table=None
    )
    seen = [f for f in range(T) if f not in (3, 4)]
    np.testing.assert_allclose(clip.keypoints[seen], hand[seen], atol=1e-5)
    np.testing.assert_allclose(
        clip.keypoints[3:5], hand[3:5], atol=1e-5
    )  # linear motion: interpolation is exact
    np.testing.assert_allclose(clip.object_pose, obj, atol=1e-5)
    assert clip.source.object_name == "002_master_chef_can"  # ycb_ids[ycb_grasp_ind] = 1
    assert clip.fps == pytest.approx(30.0) and "2 frames without a hand" in clip.source.notes


def test_dexycb_placed_on_the_table_keeps_geometry(tmp_path):
    write_dexycb(tmp_path)
    raw = load_dexycb_sequence(tmp_path, "20200709-subject-01/20200709_141754", table=None)
    placed = load_dexycb_sequence(tmp_path, "20200709-subject-01/20200709_141754", target_xy=(0.55, -0.1))
    start = placed.object_points_world(0)
    assert start[:, 2].min() == pytest.approx(0.0) and start[:, :2].mean(axis=0) == pytest.approx(
        [0.55, -0.1]
    )
    np.testing.assert_allclose(placed.hand_object_distance(), raw.hand_object_distance(), atol=1e-9)
    assert placed.table == Table()
    placed.prepare()


def test_dexycb_uses_dataset_models_when_given(tmp_path):
    write_dexycb(tmp_path)
    model = tmp_path / "models" / "002_master_chef_can"
    model.mkdir(parents=True)
    np.savetxt(model / "points.xyz", box_points(40))
    clip = load_dexycb_sequence(
        tmp_path, "20200709-subject-01/20200709_141754", models_dir=tmp_path / "models"
    )
    np.testing.assert_allclose(clip.object_points, box_points(40))


def test_dexycb_left_hand_rejected_unless_mirrored(tmp_path):
    write_dexycb(tmp_path, side="left")
    clip = load_dexycb_sequence(tmp_path, "20200709-subject-01/20200709_141754")
    with pytest.raises(ClipError, match="left hand"):
        clip.prepare()
    assert clip.prepare(mirror_left=True).side == "right"


def test_dexycb_without_any_hand(tmp_path):
    write_dexycb(tmp_path, hidden=range(T))
    with pytest.raises(ClipError, match="shows the hand"):
        load_dexycb_sequence(tmp_path, "20200709-subject-01/20200709_141754")


# --- HO-3D --------------------------------------------------------------------------------------


def write_ho3d(root, sequence="MC1", missing=(5,)):
    """Per-frame meta pickles in HO-3D's OpenGL camera frame and MANO-native joint order."""
    hand = hand_trajectory(T, start=(0.0, 0.05, 0.5))  # OpenCV camera frame, MANO order
    obj = object_trajectory(T, start=(0.02, 0.08, 0.52))
    flip = np.diag([1.0, -1.0, -1.0])
    native = np.empty_like(hand)
    native[:, HO3D_TO_MANO] = hand
    meta_dir = root / "train" / sequence / "meta"
    meta_dir.mkdir(parents=True)
    for f in range(T):
        pose_gl = np.diag([1.0, -1.0, -1.0, 1.0]) @ obj[f]
        meta = {
            "handJoints3D": None if f in missing else native[f] @ flip,
            "objRot": Rotation.from_matrix(pose_gl[:3, :3]).as_rotvec()[:, None],
            "objTrans": pose_gl[:3, 3],
            "objName": "006_mustard_bottle",
            "camMat": np.eye(3),
        }
        with (meta_dir / f"{f:04d}.pkl").open("wb") as fh:
            pickle.dump(meta, fh)
    return hand, obj


def test_ho3d_flips_opengl_and_reorders_joints(tmp_path):
    hand, obj = write_ho3d(tmp_path)
    world = random_transform(np.random.default_rng(3), 0.3)
    clip = load_ho3d_sequence(tmp_path, "MC1", world_from_camera=world, table=None)
    np.testing.assert_allclose(clip.keypoints, apply(world, hand), atol=1e-9)  # frame 5 interpolated exactly
    np.testing.assert_allclose(clip.object_pose, world @ obj, atol=1e-9)
    assert clip.source.object_name == "006_mustard_bottle"


def test_ho3d_upright_camera_estimate_puts_scene_on_table(tmp_path):
    hand, _ = write_ho3d(tmp_path)
    clip = load_ho3d_sequence(tmp_path, "MC1")
    # camera y points down: the world z of a point is minus its camera y, up to a shift
    np.testing.assert_allclose(
        np.diff(clip.keypoints[..., 2], axis=0), -np.diff(hand[..., 1], axis=0), atol=1e-9
    )
    lowest = min(clip.keypoints[..., 2].min(), clip.object_points_world()[..., 2].min())
    assert lowest == pytest.approx(0.012)
    assert "up assumed" in clip.source.notes


def test_ho3d_empty_sequence(tmp_path):
    with pytest.raises(ClipError, match="no meta"):
        load_ho3d_sequence(tmp_path, "NOPE")


# --- generic pipeline npz -----------------------------------------------------------------------


def test_pipeline_npz_fits_object_poses_from_per_frame_points(tmp_path):
    hand = hand_trajectory(T, start=(0.0, 0.05, 0.5))
    obj = object_trajectory(T, start=(0.02, 0.08, 0.52))
    points = box_points(60)
    per_frame = np.stack([apply(p, points) for p in obj])
    valid = np.ones(T, dtype=bool)
    valid[[2, 7, 8]] = False
    hand_mm = hand * 1000
    hand_mm[~valid] = 0.0  # what a pipeline writes where it found no hand
    np.savez(
        tmp_path / "video.npz",
        keypoints=hand_mm,
        fps=30.0,
        object_points=per_frame * 1000,
        units="mm",
        valid=valid,
        frame="world",
        object_name="mug",
    )
    clip = load_pipeline_npz(tmp_path / "video.npz", table=None)
    np.testing.assert_allclose(clip.keypoints, hand, atol=1e-9)
    np.testing.assert_allclose(clip.object_points_world(), per_frame, atol=1e-9)
    assert clip.source.object_name == "mug" and clip.fps == pytest.approx(30.0)


def test_pipeline_npz_with_object_pose_and_camera(tmp_path):
    hand = hand_trajectory(T)
    world = random_transform(np.random.default_rng(5))
    np.savez(
        tmp_path / "v.npz",
        keypoints=hand,
        timestamps=np.arange(T) / 25.0,
        object_points=box_points(),
        object_pose=object_trajectory(T),
        camera_to_world=world,
    )
    clip = load_pipeline_npz(tmp_path / "v.npz", table=None)
    np.testing.assert_allclose(clip.keypoints, apply(world, hand), atol=1e-9)


@pytest.mark.parametrize(
    ("arrays", "message"),
    [
        ({"object_points": box_points()}, "missing required array 'keypoints'"),
        ({"keypoints": hand_trajectory(T), "object_points": box_points()}, "needs timestamps"),
        ({"keypoints": hand_trajectory(T), "fps": 30.0, "object_points": box_points()}, "needs object_pose"),
        (
            {
                "keypoints": hand_trajectory(T),
                "fps": 30.0,
                "object_points": box_points(),
                "object_pose": np.eye(4),
            },
            r"\(T, 4, 4\)",
        ),
        (
            {
                "keypoints": hand_trajectory(T),
                "fps": 30.0,
                "object_points": np.zeros((T, 5, 3)),
                "units": "cm",
            },
            "units",
        ),
    ],
)
def test_pipeline_npz_errors(tmp_path, arrays, message):
    np.savez(tmp_path / "bad.npz", **arrays)
    with pytest.raises(ClipError, match=message):
        load_pipeline_npz(tmp_path / "bad.npz")


def test_fit_rigid_recovers_transforms():
    rng = np.random.default_rng(0)
    poses = np.stack([random_transform(rng) for _ in range(5)])
    ref = box_points(30)
    np.testing.assert_allclose(fit_rigid(ref, np.stack([apply(p, ref) for p in poses])), poses, atol=1e-9)


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    drop=st.sets(st.sampled_from(["timestamps", "fps", "object_pose", "valid"])),
    overrides=st.dictionaries(
        st.sampled_from(
            ["keypoints", "fps", "valid", "object_points", "object_pose", "camera_to_world", "units"]
        ),
        st.one_of(
            st.text(max_size=3),
            st.floats(allow_nan=True, allow_infinity=True),
            hnp.arrays(
                st.sampled_from([np.float64, np.int8, np.bool_, "U2"]),
                hnp.array_shapes(max_dims=3, max_side=T + 1),
                elements=None,
            ),
        ),
        max_size=3,
    ),
)
def test_pipeline_npz_any_content_loads_or_raises_clip_error(tmp_path, drop, overrides):
    arrays = {
        "keypoints": hand_trajectory(T),
        "fps": 30.0,
        "valid": np.ones(T, bool),
        "object_points": box_points(),
        "object_pose": object_trajectory(T),
        "frame": "camera",
    }
    arrays = {k: v for k, v in arrays.items() if k not in drop} | overrides
    np.savez(tmp_path / "fuzz.npz", **arrays)
    try:
        clip = load_pipeline_npz(tmp_path / "fuzz.npz")
    except ClipError:
        return
    assert clip.keypoints.shape[1:] == (21, 3) and np.all(np.isfinite(clip.keypoints))


def test_conversion_cli_writes_loadable_clips(tmp_path, capsys):
    import importlib.util
    from pathlib import Path

    from lerobot_hop.datasets import HandObjectClip

    script = Path(__file__).parents[2] / "conversion" / "to_clips.py"
    spec = importlib.util.spec_from_file_location("to_clips", script)
    to_clips = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(to_clips)
    write_dexycb(tmp_path / "dexycb", side="left")
    assert to_clips.main(["dexycb", str(tmp_path / "dexycb"), "--out", str(tmp_path / "out")]) == 0
    (written,) = sorted((tmp_path / "out").glob("*.npz"))
    clip = HandObjectClip.load(written)
    assert clip.source.dataset == "dexycb" and clip.side == "left"  # saved as observed; prepare() mirrors
    assert "wrote 1 clips" in capsys.readouterr().out
