"""Shared fixtures: a tiny dataset, and one `lerobot-train --policy.type=hop` checkpoint per session."""

from pathlib import Path

import lerobot.datasets
import pytest
from hop_helpers import run_lerobot_train
from hop_tiny_dataset import write_tiny_dataset

from lerobot_hop.policies.hop import fast_reader


@pytest.fixture(scope="session")
def tiny_dataset_root(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("hop_data") / "hop_tiny"
    write_tiny_dataset(root)
    return root


@pytest.fixture(scope="session")
def tiny_depth_dataset_root(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("hop_depth_data") / "hop_tiny_depth"
    write_tiny_dataset(root, repo_id="local/hop_tiny_depth", n_episodes=4, depth_size=16)
    return root


@pytest.fixture(scope="session")
def trained_checkpoint(tiny_dataset_root, tmp_path_factory) -> Path:
    """pretrained_model/ folder of a 30-step `python -m lerobot_hop.policies.hop.train` run (LeRobot's
    lerobot-train; the batched window reader only where LeRobot has the training-dataset hook)."""
    output_dir = tmp_path_factory.mktemp("hop_train") / "run"
    result = run_lerobot_train(
        [
            "--policy.type=hop",
            "--dataset.repo_id=local/hop_tiny",
            f"--dataset.root={tiny_dataset_root}",
            "--batch_size=8",
            "--steps=30",
            "--save_freq=30",
            "--seed=0",
        ],
        output_dir,
        hop_train=True,
    )
    log = result.stdout + result.stderr
    if fast_reader.lerobot_train_wraps_datasets() or hasattr(lerobot.datasets, "register_dataset_reader"):
        assert "hop fast reader: batched windows for local/hop_tiny" in log
    else:
        assert "has no training-dataset hook, so batches come from LeRobot's reader" in log
    return output_dir / "checkpoints" / "last" / "pretrained_model"
