"""`hop-convert`: external hand-object data → `hop-clip/2` .npz files (one per sequence, or per part).

    hop-convert --source=dexycb --root=DEXYCB_ROOT --out=outputs/clips/dexycb [--serial=S] [--models=DIR]
    hop-convert --source=ho3d --root=HO3D_ROOT --out=outputs/clips/ho3d [--split=train]
                [--world_from_camera=CAMERA.txt]
    hop-convert --source=npz --root=FILE_OR_FOLDER.npz --out=outputs/clips/video
    hop-convert --source=synthetic --num=N --out=outputs/clips/synthetic [--seed=0]

Each clip is placed on the project's table (top at z = 0, centre 0.65 m ahead of the robot),
checked with ``prepare(mirror_left=True)``, and saved at its source rate. Unobserved stretches
longer than --max_gap seconds split a sequence into parts (--long_gaps=split, the default) or
reject it (--long_gaps=reject). A sequence that cannot be read or used is listed with the reason
at the end and in the JSON report (--report, default OUT/conversion_report.json); the others are
converted regardless.

Exit status: 0 every sequence converted; 2 some failed (the rest converted); 1 nothing converted.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import draccus

from lerobot_hop.choices import Choice, listed
from lerobot_hop.datasets.clip import MAX_GAP_S, ClipError, HandObjectClip

logger = logging.getLogger(__name__)
EXIT_OK, EXIT_NOTHING, EXIT_PARTIAL = 0, 1, 2
REPORT_NAME = "conversion_report.json"


class Source(Choice):
    dexycb = "dexycb"
    ho3d = "ho3d"
    npz = "npz"  # hop-pipeline/1 files (the video lifting pipeline's output)
    synthetic = "synthetic"


class LongGaps(Choice):
    split = "split"
    reject = "reject"


@dataclass
class ConvertConfig:
    source: Source = field(default=Source.npz, metadata=listed(Source))
    root: Path | None = None  # the dataset root (dexycb, ho3d), or a .npz file or a folder of them (npz)
    out: Path = Path("outputs/clips")
    num: int = 0  # synthetic: how many clips
    seed: int = 0  # synthetic: their seed
    serial: str | None = None  # DexYCB camera serial (default: the first)
    split: str = "train"  # HO-3D split
    # HO-3D: 4x4 OpenCV camera -> z-up world transform (.npy, or text: 4 rows of 4 numbers); without it
    # the camera is assumed upright
    world_from_camera: Path | None = None
    models: Path | None = None  # the dataset's models/ directory
    max_gap: float = MAX_GAP_S  # longest unobserved stretch (s) filled by interpolation
    long_gaps: LongGaps = field(default=LongGaps.split, metadata=listed(LongGaps))  # longer ones
    report: Path | None = None  # the JSON report (default OUT/conversion_report.json)

    def __post_init__(self) -> None:
        if self.source == Source.synthetic and self.num < 1:
            raise ValueError(f"--num must be >= 1 for --source=synthetic, got {self.num}")
        if self.source != Source.synthetic and self.root is None:
            raise ValueError(f"--root is required for --source={self.source}")


def npz_files(root: Path) -> list[Path]:
    """A .npz file, or every .npz in a folder (sorted)."""
    return sorted(root.glob("*.npz")) if root.is_dir() else [root]


def sources(cfg: ConvertConfig) -> Iterator[tuple[str, Callable[[], HandObjectClip]]]:
    """(sequence name, its loader) for every sequence of the source; loading is deferred, so one
    unreadable sequence fails alone."""
    if cfg.source == Source.dexycb:
        from lerobot_hop.datasets.sources.dexycb import dexycb_sequences, load_dexycb_sequence

        for seq in dexycb_sequences(cfg.root):
            yield seq, lambda seq=seq: load_dexycb_sequence(cfg.root, seq, cfg.serial, models_dir=cfg.models)
    elif cfg.source == Source.ho3d:
        from lerobot_hop.datasets.sources._common import read_transform
        from lerobot_hop.datasets.sources.ho3d import ho3d_sequences, load_ho3d_sequence

        camera = None if cfg.world_from_camera is None else read_transform(cfg.world_from_camera)
        for seq in ho3d_sequences(cfg.root, cfg.split):
            yield (
                seq,
                lambda seq=seq: load_ho3d_sequence(
                    cfg.root, seq, cfg.split, world_from_camera=camera, models_dir=cfg.models
                ),
            )
    elif cfg.source == Source.npz:
        from lerobot_hop.datasets.sources.pipeline_npz import load_pipeline_npz

        for path in npz_files(cfg.root):
            yield path.stem, lambda path=path: load_pipeline_npz(path)
    else:
        from lerobot_hop.datasets.synthetic import generate_clip

        for index in range(cfg.num):
            yield f"{cfg.seed}-{index:06d}", lambda index=index: generate_clip(cfg.seed, index)


def _reason(error: Exception) -> dict[str, str]:
    return {"error": type(error).__name__, "reason": str(error)}


def convert(name: str, load: Callable[[], HandObjectClip], cfg: ConvertConfig) -> dict:
    """One sequence: its report entry, with the files written (none when it failed)."""
    entry: dict = {"sequence": name, "files": [], "dropped_parts": []}
    try:
        clip = load()
        parts = clip.split_at_gaps(cfg.max_gap) if cfg.long_gaps == LongGaps.split else [clip]
    except Exception as error:  # a loader bug must not cost the other sequences their conversion
        return entry | _reason(error)
    stem = name.replace("/", "__")
    for k, part in enumerate(parts, start=1):
        try:
            part.prepare(mirror_left=True, max_gap_s=cfg.max_gap)
        except ClipError as error:
            entry["dropped_parts"].append({"clip": part.clip_id} | _reason(error))
            continue
        path = part.save(cfg.out / (f"{stem}__part{k}.npz" if part is not clip else f"{stem}.npz"))
        entry["files"].append(
            {
                "path": str(path),
                "frames": part.num_frames,
                "interpolated_fraction": round(part.interpolated_fraction, 4),
                "notes": part.source.notes,
            }
        )
    if not entry["files"]:  # the first part's reason stands for the sequence
        dropped = entry["dropped_parts"]
        entry |= dropped[0] if dropped else {"error": "ClipError", "reason": "no part of 2+ frames"}
    return entry


def run(cfg: ConvertConfig) -> int:
    """Convert every sequence, write the report; the exit status."""
    report_path = cfg.report or cfg.out / REPORT_NAME
    try:
        entries = [convert(name, load, cfg) for name, load in sources(cfg)]
    except ClipError as error:  # an unreadable --world_from_camera file
        logger.error("nothing converted: %s", error)
        return EXIT_NOTHING
    failed = [e for e in entries if not e["files"]]
    written = sum(len(e["files"]) for e in entries)
    status = EXIT_NOTHING if not written else EXIT_PARTIAL if failed else EXIT_OK
    report = {
        "source": cfg.source.value,
        "root": None if cfg.root is None else str(cfg.root),
        "out": str(cfg.out),
        "max_gap_s": cfg.max_gap,
        "long_gaps": cfg.long_gaps.value,
        "sequences": len(entries),
        "clips_written": written,
        "converted": [e for e in entries if e["files"]],
        "failed": [{k: e[k] for k in ("sequence", "error", "reason")} for e in failed],
        "exit_code": status,
    }
    report_path.parent.mkdir(parents=True, exist_ok=True)
    report_path.write_text(json.dumps(report, indent=2))
    print(f"wrote {written} clips from {len(entries) - len(failed)}/{len(entries)} sequences to {cfg.out}")
    if failed:
        print(f"failed ({len(failed)}):")
        for e in failed:
            print(f"  {e['sequence']}: {e['reason']}")
    print(f"report: {report_path}")
    return status


def main(argv: list[str] | None = None) -> int:
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    return run(draccus.parse(ConvertConfig, args=argv))


if __name__ == "__main__":
    raise SystemExit(main())
