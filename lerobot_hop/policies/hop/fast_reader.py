"""Batched history windows from an on-disk LeRobotDataset, for HOP's 16-step training contexts.

LeRobot's reader builds each item through `datasets` formatting, which turns rows back into Python
lists and then tensors (one `torch.tensor` call per point of a (100, 3) cloud), so a window of state
+ point cloud + action costs milliseconds. `WindowedDataset` reads each numeric column of the dataset
once into a tensor and serves a whole DataLoader batch as a few index gathers (torch's `__getitems__`
protocol). Items are identical to LeRobot's (same keys, values, dtypes, `_is_pad` masks and task
strings; tested); the data stays in the LeRobotDataset v3 files, and the cache costs RAM equal to the
numeric columns' size. 8-bit image features (grey or RGB PNG frames, such as the depth corpus's) are
decoded once into a uint8 tensor and served as LeRobot serves them (float32 in [0, 1], (C, H, W)):
a 16-step depth window then costs a gather instead of 16 PNG decodes. Datasets with videos, other
image modes, image transforms or language columns keep LeRobot's reader.

lerobot-train builds its datasets inside `train()` and, up to LeRobot 0.7.1, offers no public hook to
wrap them; this project replaces no LeRobot function, so there lerobot-train reads through LeRobot's
own reader. `docs/upstream/training_dataset_hook.md` is the small LeRobot patch that would add the
hook (`PreTrainedConfig.wrap_training_dataset`, which `HOPConfig` implements with `windowed`) and the
speed-up it unlocks. The project's own training loops (RL's demonstration windows, the tests' BC
loops) use WindowedDataset directly.
"""

import io
import logging
from collections.abc import Callable

import numpy as np
import pyarrow as pa
import torch
from lerobot.configs import PreTrainedConfig
from lerobot.datasets import LeRobotDataset, LeRobotDatasetMetadata
from lerobot.datasets.feature_utils import get_delta_indices
from PIL import Image
from torch import Tensor


def column_tensor(table: pa.Table, key: str) -> Tensor:
    """A whole numeric column as one (num_rows, *shape) tensor, in LeRobot's item dtypes.

    Like LeRobot's `torch.tensor(value)` per row: floats become float32, integers int64, bools bool.
    """
    column = table.column(key)
    parts = []
    for chunk in column.chunks:
        values = chunk.storage if isinstance(chunk, pa.ExtensionArray) else chunk
        shape = []
        while pa.types.is_list(values.type) or pa.types.is_fixed_size_list(values.type):
            n = len(values)
            values = values.flatten()
            shape.append(len(values) // max(n, 1))
        parts.append(values.to_numpy(zero_copy_only=False).reshape(len(chunk), *shape))
    array = np.concatenate(parts) if parts else np.empty(0)
    if array.dtype.kind == "f":
        array = array.astype(np.float32, copy=False)
    elif array.dtype.kind in "iu":
        array = array.astype(np.int64, copy=False)
    return torch.from_numpy(array)


# PIL modes whose frames LeRobot serves through torchvision's ToTensor as uint8 / 255.
UINT8_IMAGE_MODES = ("L", "RGB")


def _png_bytes(table: pa.Table, key: str) -> list[bytes | None]:
    return table.column(key).combine_chunks().field("bytes").to_pylist()


def image_tensor(table: pa.Table, key: str) -> Tensor:
    """A whole image column (PNG bytes) decoded into one (num_rows, C, H, W) uint8 tensor.

    Frames are decoded straight into one preallocated array: peak memory is the tensor's size."""
    frames = None
    for row, data in enumerate(_png_bytes(table, key)):
        array = np.asarray(Image.open(io.BytesIO(data)))
        chw = array[None] if array.ndim == 2 else array.transpose(2, 0, 1)
        if frames is None:
            frames = np.empty((len(table), *chw.shape), dtype=np.uint8)
        frames[row] = chw
    return torch.from_numpy(frames)


def _image_reason(table: pa.Table, key: str) -> str | None:
    """Why image column `key` is not served from a uint8 tensor, or None."""
    data = _png_bytes(table.slice(0, 1), key)
    if not data or data[0] is None:
        return f"image feature {key} is not stored as bytes in the parquet files"
    mode = Image.open(io.BytesIO(data[0])).mode
    return None if mode in UINT8_IMAGE_MODES else f"image feature {key} has PIL mode {mode}"


def _is_numeric(data_type: pa.DataType) -> bool:
    while pa.types.is_list(data_type) or pa.types.is_fixed_size_list(data_type):
        data_type = data_type.value_type
    if isinstance(data_type, pa.ExtensionType):
        return _is_numeric(data_type.storage_type)
    return pa.types.is_floating(data_type) or pa.types.is_integer(data_type) or pa.types.is_boolean(data_type)


def unsupported_reason(
    meta: LeRobotDatasetMetadata, table: pa.Table, image_transforms: Callable | None
) -> str | None:
    """Why a dataset (its metadata, parquet table and image transforms) needs LeRobot's own reader, or
    None when the batched gathers reproduce its items."""
    if meta.video_keys:
        return "it has video features"
    if meta.has_language_columns:
        return "it has language columns"
    if meta.image_keys and image_transforms is not None:
        return "it has image transforms"
    for key in meta.image_keys:
        if (reason := _image_reason(table, key)) is not None:
            return reason
    others = [f.name for f in table.schema if f.name not in meta.image_keys and not _is_numeric(f.type)]
    return f"columns {others} are not numeric" if others else None


class WindowedRows:
    """Items of a LeRobot dataset's rows, gathered in batches from its columns held as tensors."""

    def __init__(self, meta: LeRobotDatasetMetadata, table: pa.Table, delta_indices: dict[str, list[int]]):
        self.image_keys = set(meta.image_keys)
        self.columns = {
            key: image_tensor(table, key) if key in self.image_keys else column_tensor(table, key)
            for key in table.column_names
        }
        self.deltas = {key: torch.tensor(delta) for key, delta in delta_indices.items()}
        self.episode_start = torch.tensor(meta.episodes["dataset_from_index"])
        self.episode_end = torch.tensor(meta.episodes["dataset_to_index"])
        # Absolute frame index -> row of this (possibly episode-filtered) table.
        index = self.columns["index"]
        self.row_of = torch.full((int(index.max()) + 1,), -1, dtype=torch.int64)
        self.row_of[index] = torch.arange(len(index))
        self.tasks = list(meta.tasks.index)  # LeRobot names task_index i by the tasks table's i-th row

    def items(self, indices: list[int]) -> list[dict]:
        """The items of rows `indices`, as LeRobot's reader returns them."""
        batch = self.batch(torch.as_tensor(indices, dtype=torch.int64))
        tasks = batch.pop("task")
        keys = list(batch)
        rows = zip(*(batch[key].unbind(0) for key in keys), tasks, strict=True)
        return [dict(zip(keys, row[:-1], strict=True)) | {"task": row[-1]} for row in rows]

    def column(self, key: str, rows: Tensor) -> Tensor:
        """Column `key` at `rows` (any shape), in LeRobot's item dtype (images: float32 in [0, 1])."""
        values = self.columns[key][rows]
        return values.float().div_(255) if key in self.image_keys else values

    def batch(self, rows: Tensor) -> dict[str, Tensor | list[str]]:
        """Stacked items of rows `rows` (B,): windows (B, T, ...) with `_is_pad` (B, T) masks."""
        out = {key: self.column(key, rows) for key in self.columns if key not in self.deltas}
        absolute = self.columns["index"][rows, None]
        episode = self.columns["episode_index"][rows]
        start, end = self.episode_start[episode, None], self.episode_end[episode, None]
        for key, delta in self.deltas.items():
            query = absolute + delta
            out[f"{key}_is_pad"] = (query < start) | (query >= end)
            query = torch.minimum(torch.maximum(query, start), end - 1)  # pad with the episode's ends
            out[key] = self.column(key, self.row_of[query])
        out["task"] = [self.tasks[i] for i in out["task_index"].tolist()]
        return out


def _delta_indices(dataset: LeRobotDataset) -> dict[str, list[int]]:
    if not dataset.delta_timestamps:
        return {}
    return get_delta_indices(dataset.delta_timestamps, dataset.meta.fps)


class WindowedDataset(torch.utils.data.Dataset):
    """A LeRobotDataset whose items are gathered from column tensors; other attributes are the dataset's."""

    def __init__(self, dataset: LeRobotDataset):
        table = dataset.hf_dataset.data
        reason = unsupported_reason(dataset.meta, table, dataset.image_transforms)
        if reason is not None:
            raise ValueError(f"WindowedDataset cannot serve {dataset.repo_id}: {reason}.")
        self.dataset = dataset
        self.rows = WindowedRows(dataset.meta, table, _delta_indices(dataset))

    def __len__(self) -> int:
        return len(self.dataset)

    def __getattr__(self, name: str):
        if name == "dataset" or name.startswith("__"):  # not yet set (unpickling) or a protocol lookup
            raise AttributeError(name)
        return getattr(self.dataset, name)

    def __getitem__(self, idx: int) -> dict:
        return self.rows.items([idx])[0]

    def __getitems__(self, indices: list[int]) -> list[dict]:
        """The items of `indices` (DataLoader fetches a batch with one call, then collates it)."""
        return self.rows.items(indices)

    def batch(self, rows: Tensor) -> dict[str, Tensor | list[str]]:
        """Stacked items of dataset rows `rows` (B,): windows (B, T, ...) with `_is_pad` (B, T) masks."""
        return self.rows.batch(rows)


def windowed(dataset: LeRobotDataset | None) -> LeRobotDataset | WindowedDataset | None:
    """`dataset` as a WindowedDataset where that gives identical items, else unchanged."""
    if dataset is None:
        return None
    reason = unsupported_reason(dataset.meta, dataset.hf_dataset.data, dataset.image_transforms)
    if reason is not None:
        logging.info(f"hop fast reader: LeRobot's reader for {dataset.repo_id}, as {reason}")
        return dataset
    logging.info(f"hop fast reader: batched windows for {dataset.repo_id} ({len(dataset)} frames)")
    return WindowedDataset(dataset)


def lerobot_train_wraps_datasets() -> bool:
    """Whether this LeRobot's lerobot-train hands its datasets to the policy config's
    `wrap_training_dataset` (the hook proposed in docs/upstream/training_dataset_hook.md)."""
    return hasattr(PreTrainedConfig, "wrap_training_dataset")
