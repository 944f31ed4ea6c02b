"""Observation masks from a clip to the exported dataset: chunk results, provenance and card."""

import numpy as np
from dataset_helpers import box_points, hand_trajectory, object_trajectory

from lerobot_hop.datasets import ClipSource, HandObjectClip, Table
from lerobot_hop.datasets.export import Episode, load_provenance, write_dataset


def test_retarget_chunk_results_carry_the_prepared_clips_masks(tmp_path):
    from lerobot_hop.retarget import backends
    from lerobot_hop.retarget.attempt import RetargetConfig
    from lerobot_hop.retarget.clips import ClipRef
    from lerobot_hop.retarget.results import Chunk, ChunkResult

    hand_observed = np.ones(45, dtype=bool)
    hand_observed[10] = False
    clip = HandObjectClip(
        keypoints=hand_trajectory(45),
        timestamps=np.arange(45) / 30.0,
        object_points=box_points(),
        object_pose=object_trajectory(45),
        source=ClipSource("test", "seq"),
        table=Table(),
        hand_observed=hand_observed,
    )
    path = clip.save(tmp_path / "clip.npz")
    no_attempts = Chunk(0, 0, 0)
    raw = backends.run_chunk(ClipRef("clips", 0, str(path)), no_attempts, 0, RetargetConfig())
    result = ChunkResult.from_bytes(raw, arrays=False)
    assert not result.error
    assert np.flatnonzero(~np.array(result.source["hand_observed"])).tolist() == [7]  # 30 -> 20 Hz
    assert len(result.source["object_observed"]) == 30 and all(result.source["object_observed"])


def test_dataset_card_reports_the_share_of_interpolated_frames(tmp_path):
    masks = [
        ([1, 1, 0, 0, 1, 1], [1, 1, 1, 1, 1, 1]),
        ([1, 1, 1, 1, 1, 1], [1, 0, 1, 1, 1, 1]),
    ]
    rng = np.random.default_rng(0)
    episodes = [
        Episode(
            states=rng.uniform(-1, 1, (6, 23)),
            actions=rng.uniform(-1, 1, (6, 23)),
            pointclouds=rng.uniform(-1, 1, (6, 100, 3)),
            task="grasp",
            provenance={
                "source_hand_observed": [bool(v) for v in hand],
                "source_object_observed": [bool(v) for v in obj],
            },
        )
        for hand, obj in masks
    ]
    root = write_dataset(episodes, tmp_path / "ds", "local/masks", description="Test data.")
    card = (root / "README.md").read_text()
    assert "Test data. Interpolated rather than observed in the source clips: 25.0% of 12 frames" in card
    assert "(hand 16.7%, object 8.3%)" in card
    provenance = load_provenance(root)
    assert [list(m) for m in provenance["source_hand_observed"]] == [[bool(v) for v in h] for h, _ in masks]
