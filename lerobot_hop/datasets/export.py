"""Retargeted trajectories -> a LeRobotDataset (v3, LeRobot's own writer), its card, the Hub.

Frame j of an episode pairs the observation at control step j (simulated joint state φ[j], object
point cloud) with the action sent next (the servo targets of step j+1), so a T-step trajectory
gives T-1 frames. Depth images, when the job rendered them, are frame j's observation too: 1-channel
8-bit PNG frames under `observation.image`, read back as LeRobot reads any image ((1, H, W) in
[0, 1], level/255), which is what lerobot-eval makes of the tasks' `pixels`. Provenance (source
clip, attempt seed, tracking error) is kept per episode in
`meta/hop_provenance.parquet`, every attempt's metrics (kept or not) in `meta/hop_attempts.parquet`;
both travel with the dataset to the Hub. Where the provenance holds the source clip's observation
masks (one bool per control step), the card says how much of the data was interpolated.
"""

from __future__ import annotations

import contextlib
import os
import shutil
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from lerobot_hop.constants import CONTROL_FPS
from lerobot_hop.features import (
    ACTION,
    DEPTH_IMAGE,
    ENVIRONMENT_STATE,
    POINTCLOUD,
    ROBOT_TYPE,
    STATE,
    dataset_features,
)

PROVENANCE_FILE = "meta/hop_provenance.parquet"
ATTEMPTS_FILE = "meta/hop_attempts.parquet"
CARD_TAGS = ("hop", "retargeting", "dexterous-manipulation", "xarm7", "allegro")
# HandObjectClip.observation_record() as the retarget job stores it (under its "source_" prefix).
OBSERVATION_COLUMNS = ("source_hand_observed", "source_object_observed")


@dataclass
class Episode:
    """One kept trajectory: per control step arrays (T, ...) and where it came from."""

    states: np.ndarray  # (T, 23) simulated joint states φ[k]
    actions: np.ndarray  # (T, 23) servo targets sent at step k
    pointclouds: np.ndarray  # (T, P, 3) object points, robot base frame
    task: str
    provenance: dict
    depth: np.ndarray | None = None  # (T, S, S) uint8 depth images (envs.base.encode_depth)


@contextlib.contextmanager
def staged_directory(root: Path) -> Iterator[Path]:
    """A fresh directory beside `root` that replaces `root` in one rename when the block succeeds.

    So `root` never holds a half-written dataset: an interrupted writer leaves the old one (or
    none), and rerunning it starts clean.
    """
    staging = root.with_name(root.name + ".partial")
    shutil.rmtree(staging, ignore_errors=True)
    yield staging
    if root.exists():
        shutil.rmtree(root)
    os.replace(staging, root)


def create_dataset(repo_id: str, root: Path, features: dict | None = None):
    """An empty LeRobotDataset for this robot's data at `root` (20 fps, frames stored as files, no video)."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset.create(
        repo_id=repo_id,
        fps=CONTROL_FPS,
        features=dataset_features() if features is None else features,
        root=root,
        robot_type=ROBOT_TYPE,
        use_videos=False,
    )


def write_dataset(
    episodes: Iterable[Episode],
    root: str | Path,
    repo_id: str,
    attempts: pd.DataFrame | None = None,
    description: str | Callable[[], str] = "",
    license: str = "apache-2.0",
) -> Path:
    """Write all episodes to a new dataset at `root` (atomically, see `staged_directory`).

    `description` may be a callable: it is called for the card once every episode is written, so
    the card can state figures over all of them."""
    root = Path(root)
    with staged_directory(root) as staging:
        _write_episodes(episodes, staging, repo_id, attempts, description, license)
    return root


def _write_episodes(
    episodes: Iterable[Episode],
    staging: Path,
    repo_id: str,
    attempts: pd.DataFrame | None,
    description: str | Callable[[], str],
    license: str,
) -> None:
    dataset = None
    provenance = []
    for episode in episodes:
        if dataset is None:
            num_points = episode.pointclouds.shape[1]
            depth_size = None if episode.depth is None else episode.depth.shape[-1]
            dataset = create_dataset(repo_id, staging, dataset_features(num_points, depth_size=depth_size))
        states = episode.states.astype(np.float32)
        actions = episode.actions.astype(np.float32)
        clouds = episode.pointclouds.astype(np.float32)
        for j in range(len(states) - 1):
            frame = {
                STATE: states[j],
                ACTION: actions[j + 1],
                POINTCLOUD: clouds[j],
                ENVIRONMENT_STATE: clouds[j].reshape(-1),
                "task": episode.task,
            }
            if episode.depth is not None:
                frame[DEPTH_IMAGE] = depth_frame(episode.depth[j])
            dataset.add_frame(frame)
        dataset.save_episode()
        provenance.append({"episode_index": len(provenance), "task": episode.task, **episode.provenance})
    if dataset is None:
        raise ValueError("no episodes to export")
    finalize_dataset(dataset, staging)
    pd.DataFrame(provenance).to_parquet(staging / PROVENANCE_FILE, index=False)
    if attempts is not None:
        attempts.to_parquet(staging / ATTEMPTS_FILE, index=False)
    text = description() if callable(description) else description
    save_card(dataset, repo_id, " ".join(filter(None, [text, observation_note(provenance)])), license)


def depth_frame(depth: np.ndarray):
    """A (S, S) or (S, S, 1) uint8 depth image (envs.base.encode_depth) as the frame value of
    `DEPTH_IMAGE`: a grey PIL image, stored as an 8-bit PNG (LeRobot writes 1-channel arrays as
    metric depth maps only)."""
    from PIL import Image

    return Image.fromarray(np.asarray(depth, dtype=np.uint8).reshape(depth.shape[:2]), mode="L")


def finalize_dataset(dataset, root: Path) -> None:
    """`dataset.finalize()`, then one-channel stats for a depth image (see `_one_channel_stats`)."""
    dataset.finalize()
    if DEPTH_IMAGE in dataset.features:
        _one_channel_stats(Path(root), DEPTH_IMAGE)


def _one_channel_stats(root: Path, key: str) -> None:
    """LeRobot computes image stats on frames opened as RGB, so a grey image gets (3, 1, 1) stats,
    which would broadcast its (1, H, W) frames to 3 channels when normalised: keep one channel."""
    from lerobot.datasets.io_utils import load_stats, write_stats

    stats = load_stats(root)
    stats[key] = {name: value if name == "count" else value[:1] for name, value in stats[key].items()}
    write_stats(stats, root)


def observation_note(provenance: list[dict]) -> str:
    """The card's sentence on the share of source frames that were interpolated, not observed."""
    hand_column, object_column = OBSERVATION_COLUMNS
    rows = [row for row in provenance if hand_column in row and object_column in row]
    if not rows:
        return ""
    hand = np.concatenate([np.asarray(row[hand_column], dtype=bool) for row in rows])
    obj = np.concatenate([np.asarray(row[object_column], dtype=bool) for row in rows])
    return (
        f"Interpolated rather than observed in the source clips: {np.mean(~(hand & obj)):.1%} of "
        f"{len(hand)} frames (hand {np.mean(~hand):.1%}, object {np.mean(~obj):.1%}); per-step masks "
        f"in {PROVENANCE_FILE} ({', '.join(OBSERVATION_COLUMNS)})."
    )


def save_card(
    dataset, repo_id: str, description: str, license: str = "apache-2.0", tags: tuple[str, ...] = CARD_TAGS
) -> None:
    """LeRobot's dataset card (README.md at the dataset root), tagged as HOP data."""
    from lerobot.datasets.utils import create_lerobot_dataset_card

    card = create_lerobot_dataset_card(
        tags=list(tags),
        dataset_info=dataset.meta.info,
        license=license,
        repo_id=repo_id,
        dataset_description=description,
    )
    card.save(Path(dataset.root) / "README.md")


def load_provenance(root: str | Path) -> pd.DataFrame:
    return pd.read_parquet(Path(root) / PROVENANCE_FILE)


def push_dataset(
    root: str | Path, repo_id: str, private: bool = False, description: str = "", license: str = "apache-2.0"
) -> None:
    """Upload with LeRobot's `push_to_hub` (repo creation, files, card, version tag).

    The Hub address comes from `HF_ENDPOINT` (huggingface_hub reads it at import), so a mirror
    works by setting that variable; `private` makes a new repository private.
    """
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    dataset = LeRobotDataset(repo_id, root=root)
    dataset.push_to_hub(
        tags=list(CARD_TAGS),
        license=license,
        private=private,
        push_videos=False,
        dataset_description=description,
    )
