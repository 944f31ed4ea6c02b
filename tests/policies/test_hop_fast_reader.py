"""The batched window reader returns exactly LeRobot's items, and nothing in LeRobot is replaced."""

import shutil

import lerobot.datasets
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


def check_items_equal(dataset: LeRobotDataset, fast=None) -> dict:
    """Assert the batched reader's items (WindowedDataset, or `fast`) equal LeRobot's on padded and
    interior windows; one item."""
    fast = fast or fast_reader.WindowedDataset(dataset)
    # Episode starts (padded windows), interiors and episode ends.
    indices = sorted({0, 1, 15, 16, 39, 40, 41, 55, len(dataset) - 1, *range(2, len(dataset), 9)})
    expected = [dataset[i] for i in indices]
    actual = fast.__getitems__(indices)
    assert len(fast) == len(dataset)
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


def test_hop_config_wraps_the_training_dataset_in_windows(tiny_dataset_root):
    """The hook a lerobot-train with the proposed patch calls gives the batched reader."""
    dataset = windows(tiny_dataset_root)
    wrapped = HOPConfig(device="cpu").wrap_training_dataset(dataset)
    assert isinstance(wrapped, fast_reader.WindowedDataset) and len(wrapped) == len(dataset)


def test_importing_the_plugin_and_its_trainer_replaces_no_lerobot_function():
    from lerobot.datasets import factory

    import lerobot_hop  # noqa: F401
    from lerobot_hop.policies.hop import train  # noqa: F401

    for function in (
        lerobot_train.make_train_eval_datasets,
        lerobot_train.train,
        lerobot_train.update_policy,
    ):
        assert function.__module__.startswith("lerobot."), function
    assert lerobot_train.make_train_eval_datasets is factory.make_train_eval_datasets


needs_reader_registry = pytest.mark.skipif(
    not hasattr(lerobot.datasets, "register_dataset_reader"), reason="LeRobot < 0.7 has no reader registry"
)


@needs_reader_registry
@pytest.mark.parametrize(
    ("fixture", "repo_id", "episodes"),
    [("tiny_dataset_root", "local/hop_tiny", None), ("tiny_dataset_root", "local/hop_tiny", [1, 4]),
     ("tiny_depth_dataset_root", "local/hop_tiny_depth", [0, 3])],
)  # fmt: skip
def test_a_windowed_view_reads_like_the_dataset(fixture, repo_id, episodes, request, tmp_path):
    """LeRobotDataset over a hop_windows view serves LeRobot's items of the original, batched."""
    from lerobot_hop.policies.hop import windowed_storage

    root = request.getfixturevalue(fixture)
    view = windowed_storage.windowed_view(root, views=tmp_path)
    dataset = windows(root, episodes, repo_id=repo_id)
    through_view = windows(view, episodes, repo_id=repo_id)
    assert isinstance(through_view.reader, windowed_storage.WindowedReader)
    assert through_view.meta.storage_format == "hop_windows" and dataset.meta.storage_format == "lerobot"
    check_items_equal(dataset, fast=through_view)
    assert through_view.reader._rows is not None  # the batch came from the gathers


@needs_reader_registry
def test_a_view_leaves_the_dataset_alone_and_follows_its_metadata(tiny_dataset_root, tmp_path):
    from lerobot_hop.policies.hop import windowed_storage

    info = (tiny_dataset_root / "meta" / "info.json").read_text()
    view = windowed_storage.windowed_view(tiny_dataset_root, views=tmp_path)
    assert (tiny_dataset_root / "meta" / "info.json").read_text() == info
    assert (view / "data").resolve() == (tiny_dataset_root / "data").resolve()
    stamp = (view / ".hop_windows_source").read_text()
    assert windowed_storage.windowed_view(tiny_dataset_root, views=tmp_path) == view  # reused as is
    assert (view / ".hop_windows_source").read_text() == stamp
    with pytest.raises(ValueError, match="needs the default one"):
        windowed_storage.windowed_view(view, views=tmp_path / "again")
    copy = tmp_path / "copy"
    shutil.copytree(tiny_dataset_root, copy)
    copy_view = windowed_storage.windowed_view(copy, views=tmp_path)
    stats = copy / "meta" / "stats.json"
    stats.write_text(stats.read_text() + "\n")  # the dataset's metadata changes: the view follows
    assert windowed_storage.windowed_view(copy, views=tmp_path) == copy_view
    assert (copy_view / "meta" / "stats.json").read_text() == stats.read_text()
