"""Dataset loaders, each on small fixture files written in that dataset's real layout."""

import pickle

import numpy as np
import pytest
from dataset_helpers import box_points, hand_trajectory, object_trajectory, random_transform
from dataset_layouts import (
    CORRUPTIONS,
    DEXYCB_SEQUENCE,
    T,
    apply,
    corrupt,
    write_dexycb,
    write_ho3d,
    write_pipeline_npz,
)
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from lerobot_hop.datasets import ClipError, Table
from lerobot_hop.datasets.sources import load_dexycb_sequence, load_ho3d_sequence, load_pipeline_npz
from lerobot_hop.datasets.sources.pipeline_npz import fit_rigid

# --- DexYCB -------------------------------------------------------------------------------------


def test_dexycb_gives_table_frame_keypoints_and_grasped_object(tmp_path):
    hand, obj = write_dexycb(tmp_path, hidden=(3, 4))
    clip = load_dexycb_sequence(tmp_path, DEXYCB_SEQUENCE, serial="839512060362", table=None)
    np.testing.assert_allclose(clip.keypoints, hand, atol=1e-5)  # linear motion: frames 3-4 exact
    np.testing.assert_allclose(clip.object_pose, obj, atol=1e-5)
    assert clip.source.object_name == "002_master_chef_can"  # ycb_ids[ycb_grasp_ind] = 1
    assert clip.fps == pytest.approx(30.0)
    np.testing.assert_array_equal(np.flatnonzero(~clip.hand_observed), [3, 4])
    assert clip.object_observed.all() and "hand interpolated in frames 3-4 (2)" in clip.source.notes


def test_dexycb_unobserved_frames_trimmed_at_the_ends_and_marked_in_between(tmp_path):
    hand, obj = write_dexycb(tmp_path, hidden=(0, 1, 12, 13, 29), object_hidden=(2, 20))
    clip = load_dexycb_sequence(tmp_path, DEXYCB_SEQUENCE, table=None)
    assert clip.num_frames == 26 and clip.timestamps[0] == pytest.approx(3 / 30)  # frames 3..28 kept
    np.testing.assert_array_equal(np.flatnonzero(~clip.hand_observed) + 3, [12, 13])
    np.testing.assert_array_equal(np.flatnonzero(~clip.object_observed) + 3, [20])
    np.testing.assert_allclose(clip.keypoints, hand[3:29], atol=1e-5)
    np.testing.assert_allclose(clip.object_pose, obj[3:29], atol=1e-5)  # constant spin: slerp exact
    for note in (
        "frames 0-2 trimmed",
        "frames 29 trimmed",
        "hand interpolated in frames 12-13 (2)",
        "object interpolated in frames 20 (1)",
    ):
        assert note in clip.source.notes
    assert clip.interpolated_fraction == pytest.approx(3 / 26)


def test_dexycb_tagged_yaml_read_without_running_anything(tmp_path):
    hand, _ = write_dexycb(tmp_path / "tagged", tagged=True)
    assert "!!python/tuple" in next((tmp_path / "tagged" / "calibration").rglob("*.yml")).read_text()
    clip = load_dexycb_sequence(tmp_path / "tagged", DEXYCB_SEQUENCE, table=None)
    np.testing.assert_allclose(clip.keypoints, hand, atol=1e-5)
    extrinsics = next((tmp_path / "tagged" / "calibration").rglob("*.yml"))
    extrinsics.write_text(f"!!python/object/apply:os.system ['touch {tmp_path / 'ran'}']\n")
    with pytest.raises(ClipError, match=r"extrinsics\.yml: .*python/object/apply"):
        load_dexycb_sequence(tmp_path / "tagged", DEXYCB_SEQUENCE)
    assert not (tmp_path / "ran").exists()


def test_dexycb_millimetres_rejected_by_the_loader(tmp_path):
    write_dexycb(tmp_path, scale=1000.0)
    with pytest.raises(ClipError, match=r"836212060125: hand span 192 m.*millimetres"):
        load_dexycb_sequence(tmp_path, DEXYCB_SEQUENCE)


@pytest.mark.parametrize("kind", CORRUPTIONS)
def test_dexycb_damaged_label_file_named(tmp_path, kind):
    write_dexycb(tmp_path)
    corrupt(tmp_path / DEXYCB_SEQUENCE / "836212060125" / "labels_000007.npz", kind)
    with pytest.raises(ClipError, match=r"labels_000007\.npz: (empty|not an \.npz)"):
        load_dexycb_sequence(tmp_path, DEXYCB_SEQUENCE)


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        (lambda seq, cal: (seq / "meta.yml").write_text("serials: [unclosed"), r"meta\.yml: .*flow sequence"),
        (
            lambda seq, cal: (seq / "meta.yml").write_text("num_frames: 3\n"),
            r"meta\.yml: missing or bad field",
        ),
        (lambda seq, cal: (cal / "extrinsics.yml").write_text("extrinsics: {}\n"), "no extrinsics for"),
        (
            lambda seq, cal: np.savez(
                seq / "836212060125" / "labels_000002.npz",
                joint_3d=np.zeros((1, 20, 3)),
                pose_y=np.zeros((3, 3, 4)),
            ),
            r"labels_000002\.npz: joint_3d has shape \(1, 20, 3\)",
        ),
        (
            lambda seq, cal: np.savez(
                seq / "836212060125" / "labels_000002.npz",
                joint_3d=np.zeros((1, 21, 3)),
                pose_y=np.ones((3, 3, 4)),
            ),
            r"labels_000002\.npz: pose_y\[1\] is not a rigid transform",
        ),
    ],
)
def test_dexycb_bad_metadata_and_shapes_named(tmp_path, damage, message):
    write_dexycb(tmp_path)
    damage(tmp_path / DEXYCB_SEQUENCE, tmp_path / "calibration" / "extrinsics_20200702-afternoon")
    with pytest.raises(ClipError, match=message):
        load_dexycb_sequence(tmp_path, DEXYCB_SEQUENCE)


def test_dexycb_placed_on_the_table_keeps_geometry(tmp_path):
    write_dexycb(tmp_path)
    raw = load_dexycb_sequence(tmp_path, DEXYCB_SEQUENCE, table=None)
    placed = load_dexycb_sequence(tmp_path, DEXYCB_SEQUENCE, target_xy=(0.55, -0.1))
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
    clip = load_dexycb_sequence(tmp_path, DEXYCB_SEQUENCE, models_dir=tmp_path / "models")
    np.testing.assert_allclose(clip.object_points, box_points(40))


def test_dexycb_left_hand_rejected_unless_mirrored(tmp_path):
    write_dexycb(tmp_path, side="left")
    clip = load_dexycb_sequence(tmp_path, DEXYCB_SEQUENCE)
    with pytest.raises(ClipError, match="left hand"):
        clip.prepare()
    assert clip.prepare(mirror_left=True).side == "right"


def test_dexycb_without_any_hand(tmp_path):
    write_dexycb(tmp_path, hidden=range(T))
    with pytest.raises(ClipError, match="no frame has both the hand and the object pose"):
        load_dexycb_sequence(tmp_path, DEXYCB_SEQUENCE)


# --- HO-3D --------------------------------------------------------------------------------------


def test_ho3d_flips_opengl_and_reorders_joints(tmp_path):
    hand, obj = write_ho3d(tmp_path)
    world = random_transform(np.random.default_rng(3), 0.3)
    clip = load_ho3d_sequence(tmp_path, "MC1", world_from_camera=world, table=None)
    np.testing.assert_allclose(clip.keypoints, apply(world, hand), atol=1e-9)  # frame 5 interpolated exactly
    np.testing.assert_allclose(clip.object_pose, world @ obj, atol=1e-9)
    assert clip.source.object_name == "006_mustard_bottle" and "world_from_camera given" in clip.source.notes
    np.testing.assert_array_equal(np.flatnonzero(~clip.hand_observed), [5])


def test_ho3d_unobserved_frames_trimmed_at_the_ends_and_marked_in_between(tmp_path):
    hand, obj = write_ho3d(tmp_path, missing=(0, 14, 15, 16, 29), object_missing=(1, 22))
    clip = load_ho3d_sequence(tmp_path, "MC1", world_from_camera=np.eye(4), table=None)
    assert clip.num_frames == 27 and clip.timestamps[0] == pytest.approx(2 / 30)  # frames 2..28
    np.testing.assert_array_equal(np.flatnonzero(~clip.hand_observed) + 2, [14, 15, 16])
    np.testing.assert_array_equal(np.flatnonzero(~clip.object_observed) + 2, [22])
    np.testing.assert_allclose(clip.keypoints, hand[2:29], atol=1e-9)
    np.testing.assert_allclose(clip.object_pose, obj[2:29], atol=1e-9)
    assert "frames 0-1 trimmed" in clip.source.notes and "frames 29 trimmed" in clip.source.notes
    assert "hand interpolated in frames 14-16 (3)" in clip.source.notes
    assert clip.gaps()[0].seconds == pytest.approx(4 / 30)  # frame 13 to frame 17


def test_ho3d_millimetres_rejected_by_the_loader(tmp_path):
    write_ho3d(tmp_path, scale=1000.0)
    with pytest.raises(ClipError, match=r"MC1/meta: hand span 192 m, over 0.3 m: keypoints in millimetres"):
        load_ho3d_sequence(tmp_path, "MC1")


@pytest.mark.parametrize("kind", CORRUPTIONS)
def test_ho3d_damaged_meta_file_named(tmp_path, kind):
    write_ho3d(tmp_path)
    corrupt(tmp_path / "train" / "MC1" / "meta" / "0007.pkl", kind)
    with pytest.raises(ClipError, match=r"0007\.pkl: (empty file|corrupt or truncated pickle)"):
        load_ho3d_sequence(tmp_path, "MC1")


def test_ho3d_wrong_shapes_and_camera_pose_rejected(tmp_path):
    write_ho3d(tmp_path)
    with pytest.raises(ClipError, match="world_from_camera is not a rigid transform"):
        load_ho3d_sequence(tmp_path, "MC1", world_from_camera=np.diag([1.0, 1.0, 2.0, 1.0]))
    path = tmp_path / "train" / "MC1" / "meta" / "0003.pkl"
    path.write_bytes(pickle.dumps({"handJoints3D": np.zeros((20, 3)), "objName": "006_mustard_bottle"}))
    with pytest.raises(ClipError, match=r"0003\.pkl: handJoints3D has shape \(20, 3\)"):
        load_ho3d_sequence(tmp_path, "MC1")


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
    valid, object_valid = np.ones(T, dtype=bool), np.ones(T, dtype=bool)
    valid[[0, 7, 8]] = False
    object_valid[[12, 29]] = False
    hand_mm, points_mm = hand * 1000, per_frame * 1000
    hand_mm[~valid] = 0.0  # what a pipeline writes where it found no hand
    points_mm[~object_valid] = np.nan
    np.savez(
        tmp_path / "video.npz",
        keypoints=hand_mm,
        fps=30.0,
        object_points=points_mm,
        units="mm",
        valid=valid,
        object_valid=object_valid,
        frame="world",
        object_name="mug",
    )
    clip = load_pipeline_npz(tmp_path / "video.npz", table=None)
    np.testing.assert_allclose(clip.keypoints, hand[1:29], atol=1e-9)  # frames 0 and 29 trimmed
    seen = clip.object_observed
    np.testing.assert_allclose(clip.object_points_world()[seen], per_frame[1:29][seen], atol=1e-9)
    # frame 12 interpolated about the points' centroid, which moves on a (slightly) curved path
    np.testing.assert_allclose(clip.object_points_world()[~seen], per_frame[1:29][~seen], atol=1e-5)
    np.testing.assert_array_equal(np.flatnonzero(~clip.hand_observed) + 1, [7, 8])
    np.testing.assert_array_equal(np.flatnonzero(~clip.object_observed) + 1, [12])
    assert clip.source.object_name == "mug" and clip.fps == pytest.approx(30.0)


@pytest.mark.parametrize("kind", CORRUPTIONS)
def test_pipeline_npz_damaged_file_named(tmp_path, kind):
    write_pipeline_npz(tmp_path / "video.npz")
    corrupt(tmp_path / "video.npz", kind)
    with pytest.raises(ClipError, match=r"video\.npz: (empty file|not an \.npz)"):
        load_pipeline_npz(tmp_path / "video.npz")


def test_pipeline_npz_millimetres_labelled_as_metres_rejected(tmp_path):
    write_pipeline_npz(tmp_path / "mm.npz", units="mm")
    assert load_pipeline_npz(tmp_path / "mm.npz").validate()
    data = dict(np.load(tmp_path / "mm.npz"))
    np.savez(tmp_path / "mm.npz", **(data | {"units": "m"}))
    with pytest.raises(ClipError, match=r"mm\.npz: hand span 192 m.*millimetres"):
        load_pipeline_npz(tmp_path / "mm.npz")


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
