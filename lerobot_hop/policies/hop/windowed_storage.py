"""HOP's batched window reader as a LeRobot dataset reader (LeRobot >= 0.7's public reader registry).

LeRobot 0.7 picks a dataset's reader by the `storage_format` in its `meta/info.json` and lets a
package register readers for new formats (`lerobot.datasets.register_dataset_reader`). lerobot-train
offers no other hook for its training dataset, so `windowed_view(root)` makes a *view* of a
default-format dataset: its own `meta/` (info.json saying `storage_format: "hop_windows"`) beside
links to the dataset's unchanged data files. `LeRobotDataset(repo_id, root=view)` then reads through
`WindowedReader`: LeRobot's default reader whose batched reads are `fast_reader.WindowedRows` gathers
(items identical to LeRobot's; tested). The dataset itself is never modified, and datasets the
gathers do not cover (videos, language, image transforms) read exactly as LeRobot reads them.

Views live under `$HF_LEROBOT_HOME/hop_windows/`, one per dataset root, so a run resumed from its
train_config.json finds its view again; `python -m lerobot_hop.policies.hop.train` makes them.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import logging
import shutil
from pathlib import Path

from lerobot.datasets import LeRobotDatasetMetadata, register_dataset_reader
from lerobot.datasets.dataset_reader import DatasetReader
from lerobot.utils.constants import HF_LEROBOT_HOME
from lerobot.utils.import_utils import get_safe_default_video_backend

from lerobot_hop.policies.hop.fast_reader import WindowedRows, unsupported_reason

STORAGE_FORMAT = "hop_windows"
INFO = Path("meta") / "info.json"


class WindowedReader(DatasetReader):
    """LeRobot's default reader over a view's linked files, serving batches as column gathers."""

    def __init__(self, meta: LeRobotDatasetMetadata, root: str | Path, episodes, delta_timestamps,
                 image_transforms, tolerance_s: float = 1e-4, return_uint8: bool = False,
                 depth_output_unit: str | None = None, **unused) -> None:  # fmt: skip
        options = {"depth_output_unit": depth_output_unit} if depth_output_unit else {}
        super().__init__(meta, Path(root), episodes, tolerance_s, get_safe_default_video_backend(),
                         delta_timestamps, image_transforms, return_uint8, **options)  # fmt: skip
        if not self.try_load():
            raise FileNotFoundError(f"{root} holds no complete LeRobotDataset (meta/ and data/)")
        self._rows: WindowedRows | None = None
        self._unsupported = unsupported_reason(meta, self.hf_dataset.data, image_transforms)
        if self._unsupported:
            logging.info(f"hop windows: LeRobot's reader for {meta.repo_id}, as {self._unsupported}")
        else:
            logging.info(f"hop fast reader: batched windows for {meta.repo_id} ({self.num_frames} frames)")

    def get_items(self, indices: list[int]) -> list[dict]:
        if self._unsupported or self._image_transforms is not None:
            return super().get_items(indices)
        if self._rows is None:  # built on first use, so DataLoader workers build their own
            self._rows = WindowedRows(self._meta, self.hf_dataset.data, self.delta_indices or {})
        return self._rows.items(indices)

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_rows": None}


DATASET_READER = WindowedReader


def localize_root(repo_id, root, revision=None, **kwargs) -> Path:
    """The reader contract's hook for object-store roots: views are local directories only."""
    raise FileNotFoundError(f"{STORAGE_FORMAT} views are local directories, not {root}")


def register() -> None:
    """Make LeRobot read `storage_format: hop_windows` datasets with WindowedReader (idempotent)."""
    register_dataset_reader(STORAGE_FORMAT, __name__)


def windowed_view(root: str | Path, views: Path | None = None) -> Path:
    """The view of the default-format dataset at `root` that LeRobot reads through WindowedReader.

    Its meta/ is a copy of the dataset's, rebuilt (under a lock, so processes sharing a dataset never
    see a half-written view) whenever the dataset's meta/ has changed since."""
    root = Path(root).resolve()
    info = json.loads((root / INFO).read_text())
    if info.get("storage_format") not in (None, "lerobot"):
        raise ValueError(
            f"{root} has storage_format {info['storage_format']!r}; a view needs the default one"
        )
    views = views or HF_LEROBOT_HOME / STORAGE_FORMAT
    view = views / f"{root.name}-{hashlib.sha1(str(root).encode()).hexdigest()[:12]}"
    digest = hashlib.sha1()
    for path in sorted((root / "meta").rglob("*")):
        if path.is_file():
            digest.update(str(path.relative_to(root)).encode() + path.read_bytes())
    stamp = view / ".hop_windows_source"
    views.mkdir(parents=True, exist_ok=True)
    with open(view.with_suffix(".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if stamp.exists() and stamp.read_text() == f"{root}\n{digest.hexdigest()}":
            return view
        shutil.rmtree(view, ignore_errors=True)
        shutil.copytree(root / "meta", view / "meta")
        (view / INFO).write_text(json.dumps({**info, "storage_format": STORAGE_FORMAT}, indent=4))
        for entry in root.iterdir():
            if entry.name != "meta":
                (view / entry.name).symlink_to(entry)
        stamp.write_text(f"{root}\n{digest.hexdigest()}")
    return view
