"""Per-chunk result files: the unit of progress that makes a job resumable.

A chunk is a range of attempts on one clip. Its result (every attempt's metrics, the kept
trajectories, or the clip's error) is written to a temporary name and renamed into place, so a
file either exists complete or not at all, whatever kills the job. Rerunning a job skips chunks
whose file exists; the dataset is rebuilt from all chunk files in (clip, attempt) order, so it
never holds a duplicated or missing episode.
"""

from __future__ import annotations

import io
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lerobot_hop.retarget.attempt import AttemptResult

ARRAYS = ("states", "actions", "errors", "pointclouds", "contacts", "depth")
OPTIONAL = ("depth",)  # only in the results of jobs that render it


@dataclass(frozen=True)
class Chunk:
    clip_index: int
    start: int  # first attempt
    stop: int  # one past the last attempt

    @property
    def name(self) -> str:
        return f"clip{self.clip_index:06d}_att{self.start:06d}-{self.stop:06d}.npz"


@dataclass
class ChunkResult:
    chunk: Chunk
    clip_id: str
    attempts: list[AttemptResult] = field(default_factory=list)
    error: str = ""  # set when the clip could not be retargeted at all
    source: dict = field(default_factory=dict)  # the clip's ClipSource fields, for provenance

    @property
    def kept(self) -> list[tuple[int, AttemptResult]]:
        return [(self.chunk.start + i, a) for i, a in enumerate(self.attempts) if a.metrics["kept"]]

    def to_bytes(self) -> bytes:
        """The .npz file content (also how Ray workers ship a result to the driver)."""
        arrays: dict[str, np.ndarray] = {
            "header": np.array(
                json.dumps(
                    {
                        "chunk": [self.chunk.clip_index, self.chunk.start, self.chunk.stop],
                        "clip_id": self.clip_id,
                        "error": self.error,
                        "source": self.source,
                        "metrics": [a.metrics for a in self.attempts],
                    }
                )
            )
        }
        for attempt, result in self.kept:
            for name in ARRAYS:
                if name not in OPTIONAL or getattr(result, name) is not None:
                    arrays[f"{attempt}.{name}"] = getattr(result, name)
        buffer = io.BytesIO()
        np.savez_compressed(buffer, **arrays)
        return buffer.getvalue()

    @classmethod
    def from_bytes(cls, data: bytes | Path, arrays: bool = True) -> ChunkResult:
        """Parse a result; `arrays=False` reads only the metrics (npz members load lazily)."""
        with np.load(io.BytesIO(data) if isinstance(data, bytes) else data, allow_pickle=False) as npz:
            header = json.loads(str(npz["header"]))
            chunk = Chunk(*header["chunk"])
            attempts = []
            for i, metrics in enumerate(header["metrics"]):
                wanted = ARRAYS if arrays and metrics["kept"] else ()
                keys = {n: f"{chunk.start + i}.{n}" for n in wanted}
                keys = {n: k for n, k in keys.items() if n not in OPTIONAL or k in npz.files}
                attempts.append(AttemptResult(metrics, **{n: npz[k] for n, k in keys.items()}))
        return cls(chunk, header["clip_id"], attempts, header["error"], header["source"])


def write_atomic(path: Path, data: bytes) -> None:
    """Write `data` so that `path` appears complete or not at all (rename is atomic on POSIX)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with tmp.open("wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def load_result(path: Path, arrays: bool = True) -> ChunkResult | None:
    """The chunk result at `path`, or None if it is absent or unreadable (then it is recomputed)."""
    try:
        return ChunkResult.from_bytes(path, arrays)
    except (OSError, ValueError, KeyError, EOFError):
        return None
