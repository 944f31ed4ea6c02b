"""Retargeting speed on this machine: optimiser alone, simulator in the loop, whole attempts.

    .venv/bin/python benchmarks/retarget.py [--clips 6] [--attempts 4] [--json out.json]

Measured on synthetic clips (the job's default source and config):
- optimiser: Eq. 1 per frame with NLopt L-BFGS, warm-started, φ = previous solution, no simulator:
  ms/frame and objective evaluations/frame;
- sim in the loop: full attempts with pruning off (every frame optimised, executed in MuJoCo and
  checked), frames/s on one core;
- attempts/minute: the job's local backend on all cores with the default pruning (attempts stop
  at their first violation), as `hop-retarget` runs them;
- peak resident memory of the driver and of the largest worker.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import time
from dataclasses import replace

import numpy as np

from lerobot_hop.datasets.synthetic import generate_clip
from lerobot_hop.retarget.attempt import ClipRetargeter, PruneConfig, RetargetConfig, prepare_clip
from lerobot_hop.retarget.backends import RayConfig, run_tasks
from lerobot_hop.retarget.clips import ClipRef
from lerobot_hop.retarget.randomize import attempt_seed
from lerobot_hop.retarget.results import Chunk, ChunkResult
from lerobot_hop.retarget.sim import SimConfig


def bench_optimizer(clips, config: RetargetConfig) -> dict:
    frames, evals, seconds = 0, 0, 0.0
    for clip in clips:
        retargeter = ClipRetargeter(clip, config)
        opt = retargeter.optimizer
        setup = retargeter.setup(attempt_seed(0, 0, 0))
        q = opt.solve(retargeter.targets[0], setup.q_init, setup.q_init, smoothness=0.0, max_evals=600)
        start_evals, start = opt.evaluations, time.perf_counter()
        for target in retargeter.targets[1:]:
            q = opt.solve(target, q, q)
        seconds += time.perf_counter() - start
        frames += len(retargeter.targets) - 1
        evals += opt.evaluations - start_evals
    return {"ms_per_frame": 1000 * seconds / frames, "evals_per_frame": evals / frames, "frames": frames}


def bench_sim_loop(clips, config: RetargetConfig) -> dict:
    unpruned = replace(
        config, prune=PruneConfig(max_error=np.inf, early_stop=False), sim=SimConfig(forbidden=())
    )
    frames, seconds = 0, 0.0
    for clip in clips:
        retargeter = ClipRetargeter(clip, unpruned)
        start = time.perf_counter()
        result = retargeter.run(retargeter.setup(attempt_seed(0, 0, 0)))
        seconds += time.perf_counter() - start
        frames += result.metrics["steps_simulated"]
    return {"frames_per_s_per_core": frames / seconds, "frames": frames}


def bench_attempts(num_clips: int, attempts: int, config: RetargetConfig, workers: int) -> dict:
    tasks = [
        (ClipRef("synthetic", i, "100"), Chunk(i, a, a + 1))
        for i in range(num_clips)
        for a in range(attempts)
    ]
    start = time.perf_counter()
    kept = frames = 0
    for data in run_tasks(tasks, 0, config, "local", workers, RayConfig()):
        result = ChunkResult.from_bytes(data, arrays=False)
        kept += len(result.kept)
        frames += sum(a.metrics["steps_simulated"] for a in result.attempts)
    minutes = (time.perf_counter() - start) / 60
    return {
        "attempts_per_minute": len(tasks) / minutes,
        "workers": workers,
        "attempts": len(tasks),
        "keep_rate": kept / len(tasks),
        "simulated_frames_per_s": frames / minutes / 60,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--clips", type=int, default=6)
    parser.add_argument("--attempts", type=int, default=4)
    parser.add_argument("--json", type=str, default=None)
    args = parser.parse_args()
    config = RetargetConfig()
    clips = [prepare_clip(generate_clip(100, i), config) for i in range(min(args.clips, 3))]
    workers = os.cpu_count() or 1
    results = {
        "optimizer": bench_optimizer(clips, config),
        "sim_in_the_loop": bench_sim_loop(clips, config),
        "attempts": bench_attempts(args.clips, args.attempts, config, workers),
        "peak_rss_mb": {
            "driver": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            "largest_worker": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024,
        },
        "machine": {"cpus": workers},
        "config": {"time_scale": config.time_scale, "max_evals": config.optimizer.max_evals},
    }
    opt, sim, att, mem = (results[k] for k in ("optimizer", "sim_in_the_loop", "attempts", "peak_rss_mb"))
    rows = [
        (
            "optimiser only",
            f"{opt['ms_per_frame']:.2f} ms/frame",
            f"{opt['evals_per_frame']:.1f} evals/frame",
        ),
        ("sim in the loop", f"{sim['frames_per_s_per_core']:.0f} frames/s/core", f"{sim['frames']} frames"),
        (
            "attempts",
            f"{att['attempts_per_minute']:.0f} attempts/min",
            f"{workers} workers, kept {att['keep_rate']:.0%}",
        ),
        ("peak memory", f"{mem['driver']:.0f} MB driver", f"{mem['largest_worker']:.0f} MB largest worker"),
    ]
    for name, value, note in rows:
        print(f"{name:18s} {value:>24s}   {note}")
    print(json.dumps(results))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=2)


if __name__ == "__main__":
    main()
