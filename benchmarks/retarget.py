"""Retargeting speed and interaction fidelity: the earlier default beside today's, in one run.

    .venv/bin/python benchmarks/retarget.py [--clips 6] [--attempts 8] [--workers 2] \\
        [--fidelity-clips 16] [--fidelity-attempts 2] [--depth-only] [--json out.json]

Configurations: `reference` (the earlier default: robot-proportioned hand anchored at the human
knuckles, NLopt L-BFGS capped at 40 evaluations, 2.5 ms physics steps, no contact rules),
`fingertips` (today's objective without the contact term: robot tips on the raw human tips, for
fidelity only) and `default` (`RetargetConfig()`).
- optimiser: Eq. 1 per frame on identical problems (the default objective; φ and the warm start
  from one shared trajectory), NLopt L-BFGS beside Levenberg-Marquardt: ms/frame (median, mean),
  evaluations/frame, mean objective and the worst per-frame objective ratio LM / NLopt;
- sim in the loop: whole attempts with pruning off, frames/s on one core, per configuration;
- attempts/minute: the job's local backend on `--workers`, one attempt per chunk, clips read from
  hop-clip files (synthetic clips 100/0.., saved first), with each configuration's pruning (kept
  attempts run the whole clip, so they cost more than pruned ones);
- fidelity: synthetic clips generate_clip(0, i), i < --fidelity-clips, one worker: keep rate and
  the summary's contact keys over kept attempts (`lerobot_hop.retarget.contact`);
- depth overhead: attempts/minute of the default with and without `depth=True` (a depth image
  of every kept step, `lerobot_hop.retarget.depth`; MUJOCO_GL=egl or osmesa), measured twice
  alternately; `--depth-only` measures only this;
- peak resident memory of the driver and of the largest worker.
"""

from __future__ import annotations

import argparse
import json
import resource
import tempfile
import time
from collections import Counter
from dataclasses import replace
from pathlib import Path

import numpy as np

from lerobot_hop.datasets.synthetic import generate_clip
from lerobot_hop.retarget.attempt import ClipRetargeter, PruneConfig, RetargetConfig, prepare_clip
from lerobot_hop.retarget.backends import RayConfig, run_tasks
from lerobot_hop.retarget.clips import ClipRef
from lerobot_hop.retarget.contact import FINGERS, ContactConfig, ContactTrace, contact_summary
from lerobot_hop.retarget.mapping import MappingConfig, robot_hand_weights
from lerobot_hop.retarget.optimizer import KeypointJacobian, OptimizerConfig, eq1_objective, make_optimizer
from lerobot_hop.retarget.randomize import attempt_seed
from lerobot_hop.retarget.results import Chunk, ChunkResult


def reference_config() -> RetargetConfig:
    """The default before interaction fidelity was measured (issue #9)."""
    return RetargetConfig(
        mapping=MappingConfig(fingertips="robot_hand", weights=robot_hand_weights(), forearm_weight=0.0),
        optimizer=OptimizerConfig(solver="nlopt"),
        sim=replace(RetargetConfig().sim, timestep=None),
        contact=ContactConfig(target_offset=None),
        prune=PruneConfig(max_hand_error=0.03, min_contact_preserved=None),
        palm_clearance=0.02,
    )


def bench_optimizer(clips, config: RetargetConfig) -> dict:
    """Both solvers on the same per-frame problems: φ = warm start = NLopt's previous solution."""
    solvers = {"nlopt": "nlopt", "lm": "lm"}
    times = {s: [] for s in solvers}
    objectives = {s: [] for s in solvers}
    evals = dict.fromkeys(solvers, 0)
    for clip in clips:
        retargeter = ClipRetargeter(clip, config)
        keypoints, weights = retargeter.mapping.robot_keypoints, retargeter.mapping.weights
        kinematics = KeypointJacobian(keypoints)
        opts = {s: make_optimizer(keypoints, weights, replace(config.optimizer, solver=s)) for s in solvers}
        setup = retargeter.setup(attempt_seed(0, 0, 0))
        targets = retargeter.targets
        q = opts["nlopt"].solve(targets[0], setup.q_init, setup.q_init, smoothness=0.0, initial=True)
        for target in targets[1:]:
            solutions = {}
            for name, opt in opts.items():
                before, start = opt.evaluations, time.perf_counter()
                solutions[name] = a = opt.solve(target, q, q)
                times[name].append(time.perf_counter() - start)
                evals[name] += opt.evaluations - before
                value = eq1_objective(kinematics(a)[0], target, weights, a - q, config.optimizer.smoothness)
                objectives[name].append(value)
            q = solutions["nlopt"]
    frames = len(times["lm"])
    out = {
        name: {
            "ms_per_frame_median": 1000 * float(np.median(times[name])),
            "ms_per_frame_mean": 1000 * float(np.mean(times[name])),
            "evals_per_frame": evals[name] / frames,
            "objective_mean": float(np.mean(objectives[name])),
        }
        for name in solvers
    }
    ratio = np.array(objectives["lm"]) / np.maximum(np.array(objectives["nlopt"]), 1e-30)
    out["lm_over_nlopt_objective"] = {"median": float(np.median(ratio)), "max": float(ratio.max())}
    out["frames"] = frames
    return out


def bench_sim_loop(clips, config: RetargetConfig) -> dict:
    unpruned = replace(
        config,
        prune=PruneConfig(
            max_error=np.inf, max_hand_error=np.inf, min_contact_preserved=None, early_stop=False
        ),
        sim=replace(config.sim, forbidden=()),
    )
    frames, seconds = 0, 0.0
    for clip in clips:
        retargeter = ClipRetargeter(clip, unpruned)
        start = time.perf_counter()
        result = retargeter.run(retargeter.setup(attempt_seed(0, 0, 0)))
        seconds += time.perf_counter() - start
        frames += result.metrics["steps_simulated"]
    return {"frames_per_s_per_core": frames / seconds, "frames": frames}


def bench_attempts(
    num_clips: int, attempts: int, config: RetargetConfig, workers: int, clip_dir: Path
) -> dict:
    """Clips are read from hop-clip files in `clip_dir` (as a converted corpus is), so the figure
    is retargeting's, not the synthetic generator's (~0.25 s per clip and worker)."""
    paths = sorted(clip_dir.glob("*.npz"))[:num_clips]
    tasks = [
        (ClipRef("clips", i, str(p)), Chunk(i, a, a + 1))
        for i, p in enumerate(paths)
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
        "frames_per_attempt": frames / len(tasks),
    }


def bench_depth_overhead(
    num_clips: int, attempts: int, config: RetargetConfig, workers: int, clip_dir
) -> dict:
    """Attempts/minute without and with depth images, alternately (the machine's load drifts)."""
    runs: dict[str, list[float]] = {"off": [], "on": []}
    for _ in range(2):
        for name, depth in (("off", False), ("on", True)):
            result = bench_attempts(num_clips, attempts, replace(config, depth=depth), workers, clip_dir)
            runs[name].append(result["attempts_per_minute"])
    off, on = np.mean(runs["off"]), np.mean(runs["on"])
    return {"attempts_per_minute": runs, "overhead": float(off / on - 1.0)}


def bench_fidelity(num_clips: int, attempts: int, config: RetargetConfig) -> dict:
    traces, reasons, clips_kept = [], Counter(), 0
    for index in range(num_clips):
        retargeter = ClipRetargeter(prepare_clip(generate_clip(0, index), config), config)
        kept_before = len(traces)
        for attempt in range(attempts):
            result = retargeter.run(retargeter.setup(attempt_seed(0, index, attempt)))
            reasons[result.metrics["reason"]] += 1
            if result.metrics["kept"]:
                traces.append(ContactTrace.from_arrays(result.contacts))
        clips_kept += len(traces) > kept_before
    summary = contact_summary(ContactTrace.concatenate(traces), config.contact)
    total = sum(reasons.values())
    return {
        "attempts": total,
        "keep_rate": len(traces) / total,
        "reasons": dict(reasons),
        "clips_with_episodes": clips_kept,
        **summary,
    }


def _pct(x) -> str:
    return "n/a" if x is None else f"{100 * x:.0f}%"


def _mm(x) -> str:
    return "n/a" if x is None else f"{1000 * x:.1f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--clips", type=int, default=6)
    parser.add_argument("--attempts", type=int, default=8)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--fidelity-clips", type=int, default=16)
    parser.add_argument("--fidelity-attempts", type=int, default=2)
    parser.add_argument("--depth-only", action="store_true", help="measure the depth overhead alone")
    parser.add_argument("--json", type=str, default=None)
    args = parser.parse_args()
    default = RetargetConfig()
    configs = {
        "reference": reference_config(),
        "fingertips": replace(default, contact=replace(default.contact, target_offset=None)),
        "default": default,
    }
    clips = [prepare_clip(generate_clip(100, i), default) for i in range(min(args.clips, 3))]
    clip_dir = Path(tempfile.mkdtemp(prefix="hop_bench_clips_"))
    for i in range(args.clips):
        generate_clip(100, i).save(clip_dir / f"clip{i:03d}.npz")
    depth = bench_depth_overhead(args.clips, args.attempts, default, args.workers, clip_dir)
    print(f"depth images: attempts/min {depth['attempts_per_minute']}, overhead {depth['overhead']:.0%}")
    if args.depth_only:
        print(json.dumps(depth))
        return
    results: dict = {"optimizer": bench_optimizer(clips, default), "depth": depth}
    for name, config in configs.items():
        results[name] = {"fidelity": bench_fidelity(args.fidelity_clips, args.fidelity_attempts, config)}
        if name != "fingertips":
            results[name]["sim_in_the_loop"] = bench_sim_loop(clips, config)
            results[name]["attempts"] = bench_attempts(
                args.clips, args.attempts, config, args.workers, clip_dir
            )
    results["peak_rss_mb"] = {
        "driver": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "largest_worker": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024,
    }

    opt = results["optimizer"]
    print(f"optimiser on {opt['frames']} identical per-frame problems (the default objective)")
    for name in ("nlopt", "lm"):
        o = opt[name]
        print(
            f"  {name:6s} {o['ms_per_frame_median']:6.3f} ms/frame median "
            f"({o['ms_per_frame_mean']:.3f} mean), "
            f"{o['evals_per_frame']:5.1f} evals/frame, mean objective {o['objective_mean']:.4g}"
        )
    ratio = opt["lm_over_nlopt_objective"]
    print(f"  objective lm / nlopt per frame: median {ratio['median']:.6f}, max {ratio['max']:.6f}")
    rows = [
        ("sim in the loop (frames/s/core)", lambda r: f"{r['sim_in_the_loop']['frames_per_s_per_core']:.0f}"),
        (f"attempts/min ({args.workers} workers)", lambda r: f"{r['attempts']['attempts_per_minute']:.0f}"),
        ("  simulated frames per attempt", lambda r: f"{r['attempts']['frames_per_attempt']:.0f}"),
        ("fidelity: attempts", lambda r: f"{r['fidelity']['attempts']}"),
        ("keep rate (fidelity clips)", lambda r: _pct(r["fidelity"]["keep_rate"])),
        ("  clips with an episode", lambda r: f"{r['fidelity']['clips_with_episodes']}"),
        ("contact frames preserved", lambda r: _pct(r["fidelity"]["contact_preserved"]["overall"])),
        *(
            (f"  {finger}", lambda r, f=finger: _pct(r["fidelity"]["contact_preserved"][f]))
            for finger in FINGERS
        ),
        (
            "contact distance median/p90 (mm)",
            lambda r: "/".join(map(_mm, r["fidelity"]["contact_distance_m"].values())),
        ),
        ("penetration p95 (mm)", lambda r: _mm(r["fidelity"]["penetration_p95_m"])),
        (
            "tip error vs human mean/p95 (mm)",
            lambda r: "/".join(map(_mm, r["fidelity"]["tip_error_vs_human_m"].values())),
        ),
    ]
    print(f"{'':34s}" + "".join(f"{name:>12s}" for name in configs))
    for label, cell in rows:
        cells = []
        for name in configs:
            try:
                cells.append(cell(results[name]))
            except KeyError:  # speed is measured for reference and default only
                cells.append("-")
        print(f"{label:34s}" + "".join(f"{c:>12s}" for c in cells))
    speedup = (
        results["default"]["attempts"]["attempts_per_minute"]
        / results["reference"]["attempts"]["attempts_per_minute"]
    )
    print(f"attempts/min default / reference configuration (both on this code): {speedup:.1f}x")
    mem = results["peak_rss_mb"]
    print(f"peak memory {mem['driver']:.0f} MB driver, {mem['largest_worker']:.0f} MB largest worker")
    print(json.dumps(results))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=2)


if __name__ == "__main__":
    main()
