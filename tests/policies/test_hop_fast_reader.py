"""The column-cached window reader returns exactly LeRobot's items, faster."""

import pytest
import torch
from lerobot.datasets import LeRobotDataset
from lerobot.datasets.factory import resolve_delta_timestamps

from lerobot_hop.policies.hop import fast_reader
from lerobot_hop.policies.hop.configuration_hop import HOPConfig


def windows(root, episodes=None) -> LeRobotDataset:
    meta = LeRobotDataset("local/hop_tiny", root=root).meta
    delta = resolve_delta_timestamps(HOPConfig(device="cpu"), meta)
    return LeRobotDataset(meta.repo_id, root=root, episodes=episodes, delta_timestamps=delta)


@pytest.mark.parametrize("episodes", [None, [1, 4]])
def test_fast_reader_items_equal_lerobot_items(tiny_dataset_root, episodes):
    dataset = windows(tiny_dataset_root, episodes)
    # Episode starts (padded windows), interiors and episode ends.
    indices = sorted({0, 1, 15, 16, 39, 40, 41, 55, len(dataset) - 1, *range(2, len(dataset), 9)})
    expected = [dataset[i] for i in indices]
    fast_reader.enable()
    try:
        actual = [dataset[i] for i in indices]
        cached = dataset.reader._hop_columns[1]
    finally:
        fast_reader.disable()
    assert {"observation.state", "observation.pointcloud", "action"} <= cached.keys()
    assert any(item["observation.state_is_pad"].any() for item in actual)
    for want, got in zip(expected, actual, strict=True):
        assert want.keys() == got.keys()
        for key, value in want.items():
            if isinstance(value, torch.Tensor):
                assert value.dtype == got[key].dtype and torch.equal(value, got[key]), key
            else:
                assert value == got[key], key
