"""The batched window reader returns exactly LeRobot's items, and lerobot-train still has its seam."""

import inspect

import lerobot
import pytest
import torch
from lerobot.datasets import LeRobotDataset
from lerobot.datasets.factory import resolve_delta_timestamps
from lerobot.scripts import lerobot_train

from lerobot_hop.policies.hop import fast_reader
from lerobot_hop.policies.hop.configuration_hop import HOPConfig


def windows(root, episodes=None, repo_id="local/hop_tiny") -> LeRobotDataset:
    meta = LeRobotDataset(repo_id, root=root).meta
    delta = resolve_delta_timestamps(HOPConfig(device="cpu"), meta)
    return LeRobotDataset(meta.repo_id, root=root, episodes=episodes, delta_timestamps=delta)


@pytest.mark.parametrize("episodes", [None, [1, 4]])
def test_windowed_items_equal_lerobot_items(tiny_dataset_root, episodes):
    check_items_equal(windows(tiny_dataset_root, episodes))


@pytest.mark.parametrize("episodes", [None, [0, 3]])
def test_windowed_depth_items_equal_lerobot_items(tiny_depth_dataset_root, episodes):
    """Depth frames come from the decoded uint8 cache exactly as LeRobot's PNG reader serves them."""
    dataset = windows(tiny_depth_dataset_root, episodes, repo_id="local/hop_tiny_depth")
    assert dataset.meta.image_keys == ["observation.image"]
    item = check_items_equal(dataset)
    assert item["observation.image"].shape == (16, 1, 16, 16)


def test_image_transforms_keep_lerobot_reader(tiny_depth_dataset_root):
    dataset = windows(tiny_depth_dataset_root, repo_id="local/hop_tiny_depth")
    dataset.set_image_transforms(lambda image: image)
    assert fast_reader.windowed(dataset) is dataset


def check_items_equal(dataset: LeRobotDataset) -> dict:
    """Assert WindowedDataset's items equal LeRobot's on padded and interior windows; one item."""
    fast = fast_reader.WindowedDataset(dataset)
    # Episode starts (padded windows), interiors and episode ends.
    indices = sorted({0, 1, 15, 16, 39, 40, 41, 55, len(dataset) - 1, *range(2, len(dataset), 9)})
    expected = [dataset[i] for i in indices]
    actual = fast.__getitems__(indices)
    assert len(fast) == len(dataset) and fast.meta is dataset.meta
    assert any(item["observation.state_is_pad"].any() for item in actual)
    for want, got in zip(expected, actual, strict=True):
        assert want.keys() == got.keys()
        for key, value in want.items():
            if isinstance(value, torch.Tensor):
                assert value.dtype == got[key].dtype and value.shape == got[key].shape, key
                assert torch.equal(value, got[key]), key
            else:
                assert value == got[key], key
    return actual[-1]


def test_dataloader_batches_equal_lerobot_batches(tiny_dataset_root):
    dataset = windows(tiny_dataset_root)
    order = torch.randperm(len(dataset), generator=torch.Generator().manual_seed(0))[:64].tolist()
    loaders = [
        torch.utils.data.DataLoader(source, batch_size=16, sampler=order)
        for source in (dataset, fast_reader.WindowedDataset(dataset))
    ]
    for want, got in zip(*loaders, strict=True):
        assert want.keys() == got.keys()
        for key in want:
            if isinstance(want[key], torch.Tensor):
                assert torch.equal(want[key], got[key]), key
            else:
                assert want[key] == got[key], key


def test_lerobot_train_still_builds_its_datasets_through_the_seam():
    """install() relies on these LeRobot internals; a LeRobot update that changes them fails here."""
    assert lerobot.__version__ in fast_reader.CHECKED_LEROBOT_VERSIONS
    assert "make_train_eval_datasets(cfg)" in inspect.getsource(lerobot_train.train)
    original = lerobot_train.make_train_eval_datasets
    try:
        fast_reader.install()
        assert lerobot_train.make_train_eval_datasets.hop_windowed
    finally:
        lerobot_train.make_train_eval_datasets = original


def test_install_refuses_an_unchecked_lerobot(monkeypatch):
    monkeypatch.setattr(lerobot, "__version__", "9.9.9")
    with pytest.raises(RuntimeError, match="checked against LeRobot"):
        fast_reader.install()
