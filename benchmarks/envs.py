"""Task env speed (control steps/s on one core) and scripted-expert success rate, per task.

.venv/bin/python benchmarks/envs.py [--episodes 50] [--seed 1000] [--json outputs/bench_envs.json]

Speed is timed around `env.step` only (20 physics steps per 50 ms control step), in two regimes:
`hold` (the robot holds its start pose: free motion, objects at rest) and `expert` (contact-rich:
grasping, carrying, pulling). Expert steps/s also includes the expert's IK (its own column).
Expert success is over `--episodes` seeded episodes of up to 600 steps, ending at success.
"""

from __future__ import annotations

import argparse
import collections
import json
import time
from pathlib import Path

import gymnasium as gym

from lerobot_hop.envs.configs import GYM_TASKS, gym_id
from lerobot_hop.envs.record import EXPERTS


def hold_steps_per_s(env_type: str, episodes: int = 3, steps: int = 200) -> float:
    """Averaged over a few seeds, since the object (and its hull count) varies per episode."""
    env = gym.make(gym_id(env_type))
    elapsed = 0.0
    for seed in range(episodes):
        env.reset(seed=seed)
        hold = env.unwrapped.joint_positions().astype("float32")
        start = time.perf_counter()
        for _ in range(steps):
            env.step(hold)
        elapsed += time.perf_counter() - start
    env.close()
    return episodes * steps / elapsed


def expert_run(env_type: str, episodes: int, seed: int) -> dict:
    env = gym.make(gym_id(env_type))
    task = env.unwrapped
    expert = EXPERTS[env_type]()
    step_time = act_time = 0.0
    steps = 0
    by_variant: dict[str, list[bool]] = collections.defaultdict(list)
    lengths = []
    for episode in range(episodes):
        env.reset(seed=seed + episode)
        expert.reset(task)
        done, info, length = False, {}, 0
        while not done:
            t0 = time.perf_counter()
            action = expert.act(task)
            t1 = time.perf_counter()
            _, _, terminated, truncated, info = env.step(action)
            t2 = time.perf_counter()
            act_time, step_time, steps, length = (
                act_time + t1 - t0,
                step_time + t2 - t1,
                steps + 1,
                length + 1,
            )
            done = terminated or truncated
        by_variant[task.variant].append(bool(info["is_success"]))
        lengths.append(length)
    env.close()
    successes = [s for results in by_variant.values() for s in results]
    return {
        "expert_success": sum(successes) / len(successes),
        "expert_success_by_variant": {k: f"{sum(v)}/{len(v)}" for k, v in sorted(by_variant.items())},
        "expert_env_steps_per_s": steps / step_time,
        "expert_act_ms": 1000 * act_time / steps,
        "mean_episode_steps": sum(lengths) / len(lengths),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--env-type", choices=sorted(GYM_TASKS), action="append", help="default: every task")
    args = parser.parse_args()
    results = {}
    for env_type in args.env_type or sorted(GYM_TASKS):
        results[env_type] = {"hold_env_steps_per_s": hold_steps_per_s(env_type)}
        results[env_type].update(expert_run(env_type, args.episodes, args.seed))
    columns = ["task", "env steps/s (hold)", "env steps/s (expert)", "expert act ms", "expert success"]
    print("| " + " | ".join(columns) + f" ({args.episodes} ep) |")
    print("|---|---|---|---|---|")
    for env_type, r in results.items():
        print(
            f"| {env_type} | {r['hold_env_steps_per_s']:.0f} | {r['expert_env_steps_per_s']:.0f} | "
            f"{r['expert_act_ms']:.2f} | {r['expert_success']:.0%} |"
        )
    for env_type, r in results.items():
        print(f"{env_type} by variant: {r['expert_success_by_variant']}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2))
    print(json.dumps(results))


if __name__ == "__main__":
    main()
