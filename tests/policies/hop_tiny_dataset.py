"""A tiny HOP-shaped LeRobotDataset, written with LeRobot's own writer.

Each episode places an object (a 100-point blob) at a random spot; the 23 joints move from a random
start toward a target that is a fixed linear function of the object centre, and the action at t is
the joint target reached at t + 1. So the action depends on both the proprio history and the object,
which the object-mask test relies on. `scale` and `offset` change the dataset's statistics. The
features are the project's shared contract (`lerobot_hop.features`), environment_state included, and
with `depth_size` a random 8-bit depth image per frame, stored as the depth corpus stores it.
"""

from pathlib import Path

import numpy as np
from lerobot.datasets import LeRobotDataset

from lerobot_hop.datasets.export import create_dataset, depth_frame
from lerobot_hop.features import DEPTH_IMAGE, ENVIRONMENT_STATE, NUM_POINTS, dataset_features

STATE_DIM = 23


def make_episode(rng: np.random.Generator, length: int, scale: float = 1.0, offset: float = 0.0) -> dict:
    """Arrays for one episode: state (L, 23), pointcloud (L, 100, 3), action (L, 23), flat cloud (L, 300)."""
    target_map = np.random.default_rng(1234).normal(size=(STATE_DIM, 3)) * 2.0  # same for every dataset
    centre = rng.uniform([0.3, -0.2, 0.0], [0.7, 0.2, 0.2])
    goal = np.tanh(target_map @ (centre - [0.5, 0.0, 0.1]) * 4.0)
    joints = np.empty((length + 1, STATE_DIM))
    joints[0] = rng.uniform(-0.5, 0.5, STATE_DIM)
    for t in range(length):
        joints[t + 1] = joints[t] + 0.2 * (goal - joints[t])
    blob = rng.normal(scale=0.03, size=(NUM_POINTS, 3))
    drift = np.linspace(0.0, 0.05, length)[:, None] * [0.0, 0.0, 1.0]
    points = centre + blob[None] + drift[:, None]
    joints = joints * scale + offset
    return {
        "observation.state": joints[:-1].astype(np.float32),
        "observation.pointcloud": points.astype(np.float32),
        "action": joints[1:].astype(np.float32),
        ENVIRONMENT_STATE: points.reshape(length, -1).astype(np.float32),
    }


def write_tiny_dataset(
    root: Path,
    repo_id: str = "local/hop_tiny",
    n_episodes: int = 6,
    episode_length: int = 40,
    seed: int = 0,
    scale: float = 1.0,
    offset: float = 0.0,
    depth_size: int | None = None,
) -> LeRobotDataset:
    """Write and finalize the dataset under `root`; returns the (write-mode) dataset object."""
    rng = np.random.default_rng(seed)
    dataset = create_dataset(repo_id, root, dataset_features(depth_size=depth_size))
    for _ in range(n_episodes):
        episode = make_episode(rng, episode_length, scale, offset)
        if depth_size is not None:
            depth = rng.integers(0, 256, size=(episode_length, depth_size, depth_size), dtype=np.uint8)
            episode[DEPTH_IMAGE] = [depth_frame(image) for image in depth]
        for t in range(episode_length):
            dataset.add_frame(
                {key: value[t] for key, value in episode.items()} | {"task": "reach the object"}
            )
        dataset.save_episode()
    dataset.finalize()
    return dataset
