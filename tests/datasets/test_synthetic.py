"""The synthetic generator: determinism, variety and physical plausibility of its clips."""

import numpy as np
import pytest

from lerobot_hop.datasets import HAND_BONES
from lerobot_hop.datasets.sources.pipeline_npz import fit_rigid
from lerobot_hop.datasets.synthetic import SyntheticConfig, generate_clip, generate_clips, without_noise

N = 24


@pytest.fixture(scope="module")
def clean_clips():
    return list(generate_clips(N, seed=11, config=without_noise()))


@pytest.fixture(scope="module")
def noisy_clips():
    return list(generate_clips(N, seed=11))


def bone_lengths(clip):
    parents, children = zip(*HAND_BONES, strict=True)
    return np.linalg.norm(clip.keypoints[:, list(children)] - clip.keypoints[:, list(parents)], axis=-1)


def moving_runs(clip):
    """Runs of frames in which the object moves (it only moves when the hand moves it)."""
    pose = clip.object_pose
    moving = np.abs(np.diff(pose, axis=0)).max(axis=(1, 2)) > 1e-9
    frames = np.flatnonzero(moving) + 1
    return np.split(frames, np.flatnonzero(np.diff(frames) > 1) + 1) if len(frames) else []


def test_deterministic_per_seed_and_index():
    a, b = generate_clip(5, 3), generate_clip(5, 3)
    np.testing.assert_array_equal(a.keypoints, b.keypoints)
    np.testing.assert_array_equal(a.object_pose, b.object_pose)
    np.testing.assert_array_equal(a.object_points, b.object_points)
    assert a.source == b.source
    c = generate_clip(5, 4)
    assert c.num_frames != a.num_frames or not np.allclose(c.keypoints, a.keypoints)
    assert next(iter(generate_clips(5, seed=5))).source.sequence_id == generate_clip(5, 0).source.sequence_id


def test_clips_are_varied(noisy_clips):
    notes = [dict(kv.split("=") for kv in c.source.notes.split()) for c in noisy_clips]
    assert len({n["task"] for n in notes}) >= 5
    assert len({n["grasp"] for n in notes}) >= 3
    assert len({c.source.object_name for c in noisy_clips}) >= 12
    assert len({n["hand_scale"] for n in notes}) >= N // 2
    assert len({c.keypoints[0].tobytes() for c in noisy_clips}) == N
    assert sum(n["task"] not in ("lift_hold", "pick_place") for n in notes) >= N // 2


def test_every_clip_validates_at_control_rate(noisy_clips):
    for clip in noisy_clips:
        out = clip.prepare()
        assert out.num_frames >= 16 and out.side == "right"


def test_bone_lengths_constant_within_noise(clean_clips, noisy_clips):
    for clip in clean_clips:
        lengths = bone_lengths(clip)
        np.testing.assert_allclose(lengths, np.broadcast_to(lengths[0], lengths.shape), atol=1e-9)
    for clip in noisy_clips:
        assert bone_lengths(clip).std(axis=0).max() < 0.005
    spans = [bone_lengths(c)[0].sum() for c in clean_clips]
    assert min(spans) > 0.5 and max(spans) < 1.0  # 20 human bones: ~0.7 m for a mean hand


def test_nothing_below_the_table(clean_clips, noisy_clips):
    for clip in clean_clips + noisy_clips:
        assert clip.keypoints[..., 2].min() >= clip.table.height
    for clip in clean_clips:  # the true object rests on the table or is carried above it
        assert clip.object_points_world()[..., 2].min() >= clip.table.height - 1e-9


def test_objects_start_and_end_within_reach_on_the_table(clean_clips):
    for clip in clean_clips:
        for t in (0, -1):
            points = clip.object_points_world(t)
            radius = np.linalg.norm(points[:, :2].mean(axis=0))
            assert 0.3 <= radius <= 0.75, clip.clip_id
        assert clip.object_points_world(0)[:, 2].min() == pytest.approx(clip.table.height, abs=1e-3)


def test_two_digits_touch_the_object_whenever_it_moves(clean_clips):
    """Fingertips, or for a lateral pinch the side of the index's last joint, within contact range."""
    distal = np.array([[4, 3], [8, 7], [12, 11], [16, 15], [20, 19]])  # (tip, DIP) per digit
    for clip in clean_clips:
        runs = moving_runs(clip)
        assert runs, f"{clip.clip_id}: the object never moves"
        frames = np.concatenate(runs)
        world = clip.object_points_world()[frames]  # (F, N, 3)
        near = clip.keypoints[frames][:, distal.ravel()]  # (F, 10, 3)
        dist = np.linalg.norm(near[:, :, None] - world[:, None], axis=-1).min(axis=-1).reshape(-1, 5, 2)
        assert np.all((dist.min(axis=-1) < 0.03).sum(axis=1) >= 2), clip.clip_id


def test_object_moves_rigidly_with_the_hand(clean_clips, noisy_clips):
    """While the object moves, the hand's rigid motion (fitted to all 21 keypoints) predicts it."""
    for clean, noisy in zip(clean_clips, noisy_clips, strict=True):
        for clip, tol in ((clean, 1e-6), (noisy, 0.02)):
            for run in moving_runs(clean):
                hand_motion = fit_rigid(clip.keypoints[run[0]], clip.keypoints[run])
                predicted = hand_motion @ clip.object_pose[run[0]]
                error = np.linalg.norm(predicted[:, :3, 3] - clip.object_pose[run, :3, 3], axis=-1)
                assert error.max() < tol, clip.clip_id


def test_config_changes_the_scene():
    table = SyntheticConfig().table
    config = SyntheticConfig(fps=20.0, tasks=("push",), num_points=64, table=type(table)(height=0.1))
    clip = generate_clip(0, 0, config)
    assert clip.fps == pytest.approx(20.0) and clip.object_points.shape == (64, 3)
    assert "task=push" in clip.source.notes and clip.keypoints[..., 2].min() >= 0.1
