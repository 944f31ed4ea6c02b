"""Convert external hand-object data into hop-clip/1 .npz files (one per sequence).

    python conversion/to_clips.py dexycb  DEXYCB_ROOT  --out outputs/clips/dexycb [--serial S] [--models DIR]
    python conversion/to_clips.py ho3d    HO3D_ROOT    --out outputs/clips/ho3d  [--split train]
    python conversion/to_clips.py npz     FILE.npz ... --out outputs/clips/video
    python conversion/to_clips.py synthetic N          --out outputs/clips/synthetic [--seed 0]

Each clip is placed on the project's table (top at z = 0, centre 0.65 m ahead of the robot),
checked with ``prepare(mirror_left=True)``, and saved at its source rate; rejected sequences are
reported with the reason and skipped.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Iterator
from pathlib import Path

from lerobot_hop.datasets import ClipError, HandObjectClip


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
        from lerobot_hop.datasets.sources.ho3d import ho3d_sequences, load_ho3d_sequence

        for seq in ho3d_sequences(args.inputs[0], args.split):
            yield (
                seq,
                lambda seq=seq: load_ho3d_sequence(args.inputs[0], seq, args.split, models_dir=args.models),
            )
    elif args.source == "npz":
        from lerobot_hop.datasets.sources.pipeline_npz import load_pipeline_npz

        for path in args.inputs:
            yield Path(path).stem, lambda path=path: load_pipeline_npz(path)
    else:
        from lerobot_hop.datasets.synthetic import generate_clip

        for index in range(int(args.inputs[0])):
            yield f"{args.seed}-{index:06d}", lambda index=index: generate_clip(args.seed, index)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("source", choices=["dexycb", "ho3d", "npz", "synthetic"])
    parser.add_argument("inputs", nargs="+", help="dataset root, .npz files, or a clip count for synthetic")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--serial", default=None, help="DexYCB camera serial (default: the first)")
    parser.add_argument("--split", default="train", help="HO-3D split")
    parser.add_argument("--models", type=Path, default=None, help="the dataset's models/ directory")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    written = rejected = 0
    for name, load in _sources(args):
        try:
            clip = load()
            clip.prepare(mirror_left=True)
        except ClipError as error:
            print(f"skipped {name}: {error}")
            rejected += 1
            continue
        clip.save(args.out / (name.replace("/", "__") + ".npz"))
        written += 1
    print(f"wrote {written} clips to {args.out} ({rejected} rejected)")
    return 0 if written else 1


if __name__ == "__main__":
    raise SystemExit(main())
