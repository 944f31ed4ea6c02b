"""Convert external hand-object data into hop-clip/2 .npz files (one per sequence, or per part).

    python conversion/to_clips.py dexycb  DEXYCB_ROOT  --out outputs/clips/dexycb [--serial S] [--models DIR]
    python conversion/to_clips.py ho3d    HO3D_ROOT    --out outputs/clips/ho3d  [--split train]
                                                       [--world-from-camera CAMERA.txt]
    python conversion/to_clips.py npz     FILE.npz ... --out outputs/clips/video
    python conversion/to_clips.py synthetic N          --out outputs/clips/synthetic [--seed 0]

Each clip is placed on the project's table (top at z = 0, centre 0.65 m ahead of the robot),
checked with ``prepare(mirror_left=True)``, and saved at its source rate. Unobserved stretches
longer than --max-gap seconds split a sequence into parts (--long-gaps split, the default) or
reject it (--long-gaps reject). A sequence that cannot be read or used is listed with the reason
at the end and in the JSON report (--report, default OUT/conversion_report.json); the others are
converted regardless.

Exit status: 0 every sequence converted; 2 some failed (the rest converted); 1 nothing converted.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

from lerobot_hop.datasets import ClipError, HandObjectClip
from lerobot_hop.datasets.clip import MAX_GAP_S

EXIT_OK, EXIT_NOTHING, EXIT_PARTIAL = 0, 1, 2
REPORT_NAME = "conversion_report.json"


def _sources(args: argparse.Namespace) -> Iterator[tuple[str, Callable[[], HandObjectClip]]]:
    if args.source == "dexycb":
        from lerobot_hop.datasets.sources.dexycb import dexycb_sequences, load_dexycb_sequence

        for seq in dexycb_sequences(args.inputs[0]):
            yield (
                seq,
                lambda seq=seq: load_dexycb_sequence(
                    args.inputs[0], seq, args.serial, models_dir=args.models
                ),
            )
    elif args.source == "ho3d":
        from lerobot_hop.datasets.sources._common import read_transform
        from lerobot_hop.datasets.sources.ho3d import ho3d_sequences, load_ho3d_sequence

        camera = None if args.world_from_camera is None else read_transform(args.world_from_camera)
        for seq in ho3d_sequences(args.inputs[0], args.split):
            yield (
                seq,
                lambda seq=seq: load_ho3d_sequence(
                    args.inputs[0], seq, args.split, world_from_camera=camera, models_dir=args.models
                ),
            )
    elif args.source == "npz":
        from lerobot_hop.datasets.sources.pipeline_npz import load_pipeline_npz

        for path in args.inputs:
            yield Path(path).stem, lambda path=path: load_pipeline_npz(path)
    else:
        from lerobot_hop.datasets.synthetic import generate_clip

        for index in range(int(args.inputs[0])):
            yield f"{args.seed}-{index:06d}", lambda index=index: generate_clip(args.seed, index)


def _reason(error: Exception) -> dict[str, str]:
    return {"error": type(error).__name__, "reason": str(error)}


def convert(name: str, load: Callable[[], HandObjectClip], args: argparse.Namespace) -> dict:
    """One sequence: its report entry, with the files written (none when it failed)."""
    entry: dict = {"sequence": name, "files": [], "dropped_parts": []}
    try:
        clip = load()
        parts = clip.split_at_gaps(args.max_gap) if args.long_gaps == "split" else [clip]
    except Exception as error:  # a loader bug must not cost the other sequences their conversion
        return entry | _reason(error)
    stem = name.replace("/", "__")
    for k, part in enumerate(parts, start=1):
        try:
            part.prepare(mirror_left=True, max_gap_s=args.max_gap)
        except ClipError as error:
            entry["dropped_parts"].append({"clip": part.clip_id} | _reason(error))
            continue
        path = part.save(args.out / (f"{stem}__part{k}.npz" if part is not clip else f"{stem}.npz"))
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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("source", choices=["dexycb", "ho3d", "npz", "synthetic"])
    parser.add_argument("inputs", nargs="+", help="dataset root, .npz files, or a clip count for synthetic")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--serial", default=None, help="DexYCB camera serial (default: the first)")
    parser.add_argument("--split", default="train", help="HO-3D split")
    parser.add_argument(
        "--world-from-camera",
        type=Path,
        default=None,
        help="HO-3D: 4x4 OpenCV camera -> z-up world transform (.npy, or text: 4 rows of 4 numbers); "
        "without it the camera is assumed upright",
    )
    parser.add_argument("--models", type=Path, default=None, help="the dataset's models/ directory")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--max-gap",
        type=float,
        default=MAX_GAP_S,
        help=f"longest unobserved stretch (s) filled by interpolation (default {MAX_GAP_S})",
    )
    parser.add_argument(
        "--long-gaps",
        choices=["split", "reject"],
        default="split",
        help="longer gaps: split the sequence into parts, or reject it",
    )
    parser.add_argument("--report", type=Path, default=None, help=f"JSON report (default OUT/{REPORT_NAME})")
    args = parser.parse_args(argv)
    report_path = args.report or args.out / REPORT_NAME
    try:
        entries = [convert(name, load, args) for name, load in _sources(args)]
    except ClipError as error:  # an unreadable --world-from-camera file
        print(f"nothing converted: {error}", file=sys.stderr)
        return EXIT_NOTHING
    failed = [e for e in entries if not e["files"]]
    written = sum(len(e["files"]) for e in entries)
    status = EXIT_NOTHING if not written else EXIT_PARTIAL if failed else EXIT_OK
    report = {
        "source": args.source,
        "inputs": [str(p) for p in args.inputs],
        "out": str(args.out),
        "max_gap_s": args.max_gap,
        "long_gaps": args.long_gaps,
        "sequences": len(entries),
        "clips_written": written,
        "converted": [e for e in entries if e["files"]],
        "failed": [{k: e[k] for k in ("sequence", "error", "reason")} for e in failed],
        "exit_code": status,
    }
    report_path.parent.mkdir(parents=True, exist_ok=True)
    report_path.write_text(json.dumps(report, indent=2))
    print(f"wrote {written} clips from {len(entries) - len(failed)}/{len(entries)} sequences to {args.out}")
    if failed:
        print(f"failed ({len(failed)}):")
        for e in failed:
            print(f"  {e['sequence']}: {e['reason']}")
    print(f"report: {report_path}")
    return status


if __name__ == "__main__":
    raise SystemExit(main())
