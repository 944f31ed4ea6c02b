"""Which clips a job retargets: references that any worker (local or on a Ray node) can resolve.

A job holds `ClipRef`s, not clips: synthetic clips are regenerated from (seed, index) where they
are used, files are read where they are used (or shipped as bytes to remote workers), so the driver
never holds a whole corpus in memory and a clip that fails to load fails only its own chunks.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, field, replace
from pathlib import Path

from lerobot_hop.datasets import HandObjectClip

SOURCES = ("synthetic", "clips", "pipeline", "dexycb", "ho3d")


@dataclass
class ClipsConfig:
    """source: synthetic (the embedded generator) | clips (a folder of hop-clip/1 .npz files) |
    pipeline (a folder of hop-pipeline/1 .npz video-pipeline outputs) | dexycb | ho3d (dataset
    root in `path`, sequence names in `sequences`). `num`: how many synthetic clips (default 8),
    or a cap on the others (default: all)."""

    source: str = "synthetic"
    num: int | None = None
    seed: int = 0
    path: str | None = None
    sequences: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class ClipRef:
    source: str
    index: int
    key: str  # synthetic: its seed; files: the path; datasets: the sequence name
    root: str = ""
    data: bytes = b""  # the file's content when shipped to a worker without the file system

    def load(self) -> HandObjectClip:
        if self.source == "synthetic":
            from lerobot_hop.datasets.synthetic import generate_clip

            return generate_clip(int(self.key), self.index)
        if self.data:
            with tempfile.NamedTemporaryFile(suffix=".npz") as f:
                f.write(self.data)
                f.flush()
                return replace(self, data=b"", key=f.name).load()
        if self.source == "clips":
            return HandObjectClip.load(self.key)
        from lerobot_hop.datasets import sources

        if self.source == "pipeline":
            return sources.load_pipeline_npz(self.key)
        if self.source == "dexycb":
            return sources.load_dexycb_sequence(self.root, self.key)
        return sources.load_ho3d_sequence(self.root, self.key)

    def shippable(self) -> ClipRef:
        """This reference with any file content inlined, for workers on other machines."""
        if self.source in ("clips", "pipeline") and not self.data:
            return replace(self, data=Path(self.key).read_bytes())
        return self


def clip_refs(config: ClipsConfig) -> list[ClipRef]:
    """The job's clips in their fixed order (episode order follows it)."""
    if config.source not in SOURCES:
        raise ValueError(f"clips.source must be one of {SOURCES}, got {config.source!r}")
    if config.source == "synthetic":
        return [ClipRef("synthetic", i, str(config.seed)) for i in range(config.num or 8)]
    if not config.path:
        raise ValueError(f"clips.source={config.source} needs clips.path")
    if config.source in ("clips", "pipeline"):
        files = sorted(Path(config.path).glob("*.npz"))
        if not files:
            raise ValueError(f"no .npz files in {config.path}")
        return [ClipRef(config.source, i, str(p)) for i, p in enumerate(files[: config.num])]
    if not config.sequences:
        raise ValueError(f"clips.source={config.source} needs clips.sequences (names under {config.path})")
    names = config.sequences[: config.num]
    return [ClipRef(config.source, i, s, root=config.path) for i, s in enumerate(names)]
