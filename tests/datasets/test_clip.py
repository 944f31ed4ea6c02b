"""The clip data model: storage, resampling, mirroring and validation errors."""

import numpy as np
import pytest
from dataset_helpers import box_points, hand_trajectory, object_trajectory
from scipy.spatial.transform import Rotation

from lerobot_hop.datasets import ClipError, ClipSource, HandObjectClip, Table


def make_clip(t: int = 45, fps: float = 30.0, **overrides) -> HandObjectClip:
    fields = dict(
        keypoints=hand_trajectory(t, fps=fps),
        timestamps=np.arange(t) / fps,
        object_points=box_points(),
        object_pose=object_trajectory(t, fps=fps),
        source=ClipSource("test", "seq-1", "box", "CC0"),
        table=Table(),
    )
    fields.update(overrides)
    return HandObjectClip(**fields)


def test_save_load_round_trip(tmp_path):
    faces = np.array([[0, 1, 2], [1, 2, 3]])
    clip = make_clip(side="left", object_vertices=box_points(4), object_faces=faces)
    loaded = HandObjectClip.load(clip.save(tmp_path / "clip.npz"))
    np.testing.assert_allclose(loaded.keypoints, clip.keypoints, atol=1e-6)
    np.testing.assert_allclose(loaded.object_points, clip.object_points, atol=1e-6)
    np.testing.assert_array_equal(loaded.timestamps, clip.timestamps)
    np.testing.assert_array_equal(loaded.object_pose, clip.object_pose)
    np.testing.assert_array_equal(loaded.object_faces, faces)
    assert (loaded.side, loaded.source, loaded.table) == ("left", clip.source, clip.table)


def test_load_rejects_other_files(tmp_path):
    np.savez(tmp_path / "other.npz", keypoints=np.zeros((3, 21, 3)))
    with pytest.raises(ClipError, match="not a clip file: schema None"):
        HandObjectClip.load(tmp_path / "other.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(ClipError, match="cannot read"):
        HandObjectClip.load(tmp_path / "junk.npz")


def test_resample_to_20hz_interpolates_motion_exactly():
    clip = make_clip(t=46, fps=30.0)  # 1.5 s
    out = clip.resample(20.0)
    assert out.num_frames == 31 and out.fps == pytest.approx(20.0)
    np.testing.assert_allclose(out.keypoints, hand_trajectory(31, fps=20.0), atol=1e-9)  # linear motion
    np.testing.assert_allclose(out.object_pose, object_trajectory(31, fps=20.0), atol=1e-9)  # constant spin


def test_resample_slerps_rotations_across_irregular_frames():
    times = np.array([0.0, 0.4, 1.0])
    pose = np.tile(np.eye(4), (3, 1, 1))
    pose[:, :3, :3] = Rotation.from_rotvec(times[:, None] * [0.0, 2.0, 0.0]).as_matrix()
    clip = make_clip(t=3, timestamps=times, keypoints=hand_trajectory(3), object_pose=pose)
    out = clip.resample(10.0)
    angles = Rotation.from_matrix(out.object_pose[:, :3, :3]).as_rotvec()[:, 1]
    np.testing.assert_allclose(angles, 2.0 * np.arange(11) / 10.0, atol=1e-9)


def test_mirror_to_right_reflects_scene_and_keeps_contacts():
    clip = make_clip(side="left", object_vertices=box_points(8), object_faces=np.array([[0, 1, 2]]))
    right = clip.mirror_to_right()
    assert right.side == "right" and right.table.center_xy == (0.65, -0.0)
    np.testing.assert_allclose(right.keypoints[..., 1], -clip.keypoints[..., 1])
    np.testing.assert_allclose(
        right.object_points_world(), clip.object_points_world() * [1, -1, 1], atol=1e-12
    )
    np.testing.assert_allclose(np.linalg.det(right.object_pose[:, :3, :3]), 1.0)
    np.testing.assert_allclose(right.hand_object_distance(), clip.hand_object_distance(), atol=1e-12)
    np.testing.assert_array_equal(right.object_faces, [[2, 1, 0]])


def test_object_points_world_matches_pose():
    clip = make_clip()
    t = 7
    expected = clip.object_points @ clip.object_pose[t, :3, :3].T + clip.object_pose[t, :3, 3]
    np.testing.assert_allclose(clip.object_points_world(t), expected)
    np.testing.assert_allclose(clip.object_points_world()[t], expected)


def test_valid_clip_prepares():
    out = make_clip().prepare()
    assert out.fps == pytest.approx(20.0) and out.num_frames == 30


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"keypoints": hand_trajectory(45) * 1000}, "look like millimetres"),
        ({"keypoints": hand_trajectory(45) * 0.1}, "below"),
        ({"side": "left"}, "left hand"),
        ({"object_pose": object_trajectory(45, start=(2.0, 0.0, 0.0))}, "never comes near the hand"),
    ],
)
def test_validate_rejects_unusable_clips(overrides, message):
    clip = make_clip(**overrides)
    with pytest.raises(ClipError, match=message) as info:
        clip.validate()
    assert info.value.clip_id == "test/seq-1"


def test_too_short_after_resampling():
    clip = make_clip(t=20, fps=30.0)  # 0.63 s -> 13 frames at 20 Hz
    with pytest.raises(ClipError, match="13 frames at 20 Hz, fewer than 16"):
        clip.validate()
    assert make_clip(t=24, fps=30.0).validate()  # 0.77 s -> 16 frames


def test_left_hand_mirrored_when_asked():
    clip = make_clip(side="left")
    with pytest.raises(ClipError, match="left hand"):
        clip.prepare()
    assert clip.prepare(mirror_left=True).side == "right"


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"keypoints": np.full((45, 21, 3), np.nan)}, "NaN or inf"),
        ({"keypoints": np.zeros((45, 20, 3))}, r"shape \(\*, 21, 3\)"),
        ({"timestamps": np.zeros(45)}, "strictly increase"),
        ({"timestamps": np.arange(44) / 30}, r"shape \(45,\)"),
        ({"object_points": np.zeros((0, 3))}, "empty"),
        ({"object_pose": np.tile(np.diag([1.0, 1.0, -1.0, 1.0]), (45, 1, 1))}, "not a rotation"),
        ({"side": "both"}, "side must be"),
        ({"keypoints": "hand"}, "must be numeric"),
        ({"object_vertices": np.zeros((3, 3))}, "come together"),
        ({"object_vertices": np.zeros((3, 3)), "object_faces": np.array([[0, 1, 5]])}, "integer indices"),
    ],
)
def test_construction_rejects_malformed_arrays(overrides, message):
    with pytest.raises(ClipError, match=message):
        make_clip(**overrides)


def hidden(t: int, frames) -> np.ndarray:
    mask = np.ones(t, dtype=bool)
    mask[list(frames)] = False
    return mask


def test_observation_masks_saved_and_old_files_load_as_observed(tmp_path):
    clip = make_clip(hand_observed=hidden(45, [3, 4]), object_observed=hidden(45, [9]))
    loaded = HandObjectClip.load(clip.save(tmp_path / "clip.npz"))
    np.testing.assert_array_equal(np.flatnonzero(~loaded.hand_observed), [3, 4])
    np.testing.assert_array_equal(np.flatnonzero(~loaded.object_observed), [9])
    data = dict(np.load(tmp_path / "clip.npz"))
    old = {k: v for k, v in data.items() if not k.endswith("_observed")} | {"schema": np.array("hop-clip/1")}
    np.savez(tmp_path / "old.npz", **old)
    v1 = HandObjectClip.load(tmp_path / "old.npz")
    assert v1.hand_observed.all() and v1.object_observed.all() and v1.num_frames == 45


def test_resampling_marks_every_frame_that_mixes_an_interpolated_one():
    clip = make_clip(hand_observed=hidden(45, [10]), object_observed=hidden(45, [30, 31]))
    out = clip.prepare()  # 30 -> 20 Hz: new frame k lies at source frame 1.5 k
    np.testing.assert_array_equal(np.flatnonzero(~out.hand_observed), [7])  # 10.5; frame 6 is 9.0
    np.testing.assert_array_equal(np.flatnonzero(~out.object_observed), [20, 21])  # 30.0 and 31.5
    assert out.interpolated_fraction == pytest.approx(3 / 30)


@pytest.mark.parametrize(
    ("fps", "missing", "ok"), [(30.0, 6, True), (30.0, 7, False), (20.0, 4, True), (20.0, 5, False)]
)
def test_gap_limit_in_seconds(fps, missing, ok):
    t = int(2 * fps)
    clip = make_clip(t=t, fps=fps, hand_observed=hidden(t, range(10, 10 + missing)))
    if ok:
        assert clip.prepare().num_frames == 40
    else:
        with pytest.raises(ClipError, match=rf"hand unobserved for .* at clip frames 10-{9 + missing} "):
            clip.prepare()


def test_long_gap_rejected_with_its_place_or_split_out():
    clip = make_clip(t=90, object_observed=hidden(90, range(40, 50)))  # 11/30 s from frame 39 to 50
    with pytest.raises(
        ClipError, match=r"object unobserved for 0.37 s at clip frames 40-49 \(t = 1.33-1.63 s\)"
    ):
        clip.validate()
    first, second = clip.split_at_gaps()
    assert (first.num_frames, second.num_frames) == (40, 40)
    assert second.timestamps[0] == pytest.approx(50 / 30) and second.object_observed.all()
    assert (first.clip_id, second.clip_id) == ("test/seq-1/part1", "test/seq-1/part2")
    assert "part 2 of 2: t = 1.67-2.97 s, cut at gaps longer than 0.25 s" in second.source.notes
    np.testing.assert_array_equal(second.keypoints, clip.keypoints[50:])
    whole = make_clip(hand_observed=hidden(45, range(10, 16)))  # 0.23 s: short enough
    assert whole.split_at_gaps() == [whole]


def test_split_trims_parts_to_fully_observed_ends():
    clip = make_clip(
        t=90, hand_observed=hidden(90, range(40, 50)), object_observed=hidden(90, [38, 39, 50, 70])
    )
    first, second = clip.split_at_gaps()
    assert first.timestamps[-1] == pytest.approx(37 / 30) and second.timestamps[0] == pytest.approx(51 / 30)
    np.testing.assert_array_equal(np.flatnonzero(~second.object_observed), [70 - 51])


@pytest.mark.parametrize(
    ("mask", "message"),
    [(np.ones(44, bool), r"shape \(45,\)"), (np.full(45, 0.5), "booleans"), ("yes", "numeric")],
)
def test_malformed_masks_rejected(mask, message):
    with pytest.raises(ClipError, match=message):
        make_clip(hand_observed=mask)
