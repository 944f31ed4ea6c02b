"""A PPO run's logs: one CSV per kind of row (and TensorBoard events), trimmed on resume so a rerun
never duplicates a row.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any


class RunLogger:
    """<output_dir>/<kind>.csv per kind of row, plus TensorBoard events when tensorboard is installed.

    A run starting at `env_steps` (0: afresh, else resumed from that checkpoint) first drops the rows
    an interrupted run logged after it, so a rerun never duplicates a row."""

    def __init__(self, output_dir: Path, tensorboard: bool, env_steps: int = 0):
        self.output_dir = output_dir
        self.files: dict[str, tuple[Any, csv.DictWriter]] = {}
        for path in output_dir.glob("*.csv"):
            keep_rows_up_to(path, env_steps)
        self.writer = None
        if tensorboard:
            try:
                from torch.utils.tensorboard import SummaryWriter
            except ImportError:  # optional: the CSV files hold everything
                SummaryWriter = None
            if SummaryWriter:
                self.writer = SummaryWriter(str(output_dir / "tensorboard"), purge_step=env_steps or None)

    def log(self, kind: str, row: dict[str, float]) -> None:
        if kind not in self.files:
            path = self.output_dir / f"{kind}.csv"
            handle = path.open("a", newline="")
            writer = csv.DictWriter(handle, fieldnames=list(row))
            if path.stat().st_size == 0:
                writer.writeheader()
            self.files[kind] = (handle, writer)
        handle, writer = self.files[kind]
        writer.writerow(row)
        handle.flush()
        if self.writer is not None:
            for key, value in row.items():
                if key != "env_steps":
                    self.writer.add_scalar(f"{kind}/{key}", value, row["env_steps"])

    def close(self) -> None:
        for handle, _ in self.files.values():
            handle.close()
        if self.writer is not None:
            self.writer.close()


def keep_rows_up_to(path: Path, env_steps: int) -> None:
    """Rewrite a log without its rows past `env_steps` (without any row for a fresh start, at 0)."""
    with path.open(newline="") as f:
        reader = csv.DictReader(f)
        fields = reader.fieldnames
        rows = [row for row in reader if env_steps and int(row["env_steps"]) <= env_steps]
    with path.open("w", newline="") as f:
        if fields and rows:
            writer = csv.DictWriter(f, fieldnames=fields)
            writer.writeheader()
            writer.writerows(rows)
