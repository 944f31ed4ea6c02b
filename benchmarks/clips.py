"""Synthetic clip generation speed, clips/s: cold (meshes loaded on first use), warm, and warm plus
``prepare()`` (validation and resampling to 20 Hz).

.venv/bin/python benchmarks/clips.py [--num 200] [--seed 0]
"""

from __future__ import annotations

import argparse
import json
import time

from lerobot_hop.datasets.synthetic import generate_clips


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--num", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    start = time.perf_counter()
    frames = sum(clip.num_frames for clip in generate_clips(args.num, seed=args.seed))
    cold = time.perf_counter() - start  # includes loading each YCB mesh once
    start, cpu = time.perf_counter(), time.process_time()
    for _ in generate_clips(args.num, seed=args.seed + 1):
        pass
    warm, warm_cpu = (
        time.perf_counter() - start,
        time.process_time() - cpu,
    )  # CPU time: robust to a busy machine
    start = time.perf_counter()
    for clip in generate_clips(args.num, seed=args.seed + 2):
        clip.prepare()
    prepared = time.perf_counter() - start
    print(
        json.dumps(
            {
                "clips": args.num,
                "frames_at_30hz": frames,
                "clips_per_s_cold": round(args.num / cold, 1),
                "clips_per_s_warm": round(args.num / warm, 1),
                "clips_per_cpu_s_warm": round(args.num / warm_cpu, 1),
                "clips_per_s_warm_with_prepare": round(args.num / prepared, 1),
            }
        )
    )


if __name__ == "__main__":
    main()
