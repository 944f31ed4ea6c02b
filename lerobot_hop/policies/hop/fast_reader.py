"""Faster history windows from an on-disk LeRobotDataset, for HOP's 16-step training contexts.

LeRobot's reader fetches each window key through `datasets` formatting, which turns every row back
into Python lists and then tensors (one `torch.tensor` call per point of a (100, 3) cloud), so a
16-step window of state + point cloud + action costs tens of milliseconds. Here each numeric
column is read once from the Arrow table into one tensor, and a window becomes an index gather.
Items are identical to LeRobot's (same keys, values, dtypes and `_is_pad` masks); the data stays in
the LeRobotDataset v3 files. The cache costs RAM equal to the windowed columns' size.

`enable()` patches `DatasetReader._query_hf_dataset` for the current process (and forked DataLoader
workers); `python -m lerobot_hop.policies.hop.train ...` runs lerobot-train with it enabled.
"""

from collections.abc import Callable

import numpy as np
import pyarrow as pa
import torch
from lerobot.datasets.dataset_reader import DatasetReader

_original_query: Callable | None = None
_NUMERIC_DTYPES = {"float32", "float64", "int64", "int32", "bool"}


def column_tensor(table: pa.Table, key: str, shape: tuple[int, ...]) -> torch.Tensor:
    """A whole fixed-shape numeric column as one (num_rows, *shape) tensor."""
    parts = []
    for chunk in table.column(key).chunks:
        values = chunk.storage if isinstance(chunk, pa.ExtensionArray) else chunk
        while pa.types.is_list(values.type) or pa.types.is_fixed_size_list(values.type):
            values = values.flatten()
        parts.append(values.to_numpy(zero_copy_only=False).reshape(len(chunk), *shape))
    return torch.from_numpy(np.concatenate(parts))


def _columns(reader: DatasetReader) -> dict[str, torch.Tensor]:
    """Column tensors of the reader's current hf_dataset, built on first use."""
    cache = getattr(reader, "_hop_columns", None)
    if cache is None or cache[0] is not reader.hf_dataset:
        features = reader._meta.features
        tensors = {
            key: column_tensor(reader.hf_dataset.data, key, tuple(features[key]["shape"]))
            for key in (reader.delta_indices or {})
            if key in features and features[key]["dtype"] in _NUMERIC_DTYPES
        }
        cache = (reader.hf_dataset, tensors)
        reader._hop_columns = cache
    return cache[1]


def _fast_query_hf_dataset(self: DatasetReader, query_indices: dict[str, list[int]]) -> dict:
    columns = _columns(self)
    slow = {key: idx for key, idx in query_indices.items() if key not in columns}
    result = _original_query(self, slow) if slow else {}
    for key, indices in query_indices.items():
        if key in columns:
            if self._absolute_to_relative_idx is not None:
                indices = [self._absolute_to_relative_idx[i] for i in indices]
            result[key] = columns[key][indices]
    return result


def enable() -> None:
    """Use column-cached window reads in every LeRobotDataset of this process."""
    global _original_query
    if _original_query is None:
        _original_query = DatasetReader._query_hf_dataset
        DatasetReader._query_hf_dataset = _fast_query_hf_dataset


def disable() -> None:
    global _original_query
    if _original_query is not None:
        DatasetReader._query_hf_dataset = _original_query
        _original_query = None
